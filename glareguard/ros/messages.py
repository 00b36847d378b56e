"""The ROS 2 messages glareguard publishes, as plain dataclasses with CDR encode/decode.

``nav_msgs/msg/OccupancyGrid`` carries the costmap and ``nav2_msgs/msg/SpeedLimit`` the slow-down.
Field order and types follow the ``.msg`` files of Jazzy (identical in Humble for these types):

- ``builtin_interfaces/Time``: int32 sec, uint32 nanosec
- ``std_msgs/Header``: Time stamp, string frame_id
- ``geometry_msgs/Pose``: Point position (float64 x, y, z), Quaternion orientation (float64 x, y, z, w)
- ``nav_msgs/MapMetaData``: Time map_load_time, float32 resolution, uint32 width, uint32 height, Pose origin
- ``nav_msgs/OccupancyGrid``: Header header, MapMetaData info, int8[] data
- ``nav2_msgs/SpeedLimit``: Header header, bool percentage, float64 speed_limit
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from glareguard.errors import InputError, SchemaError
from glareguard.ros.cdr import CdrReader, CdrWriter
from schemas.costcodes import OCCUPANCY_GRID_TABLE

NS_PER_S = 1_000_000_000


@dataclass(frozen=True)
class Time:
    """``builtin_interfaces/Time``: seconds and nanoseconds since the epoch."""

    sec: int = 0
    nanosec: int = 0

    @classmethod
    def from_ns(cls, stamp_ns: int) -> Time:
        if stamp_ns < 0:
            raise InputError(f"stamp_ns must be >= 0, got {stamp_ns}")
        sec, nanosec = divmod(int(stamp_ns), NS_PER_S)
        if sec >= 2**31:
            raise InputError(f"stamp_ns {stamp_ns} overflows builtin_interfaces/Time (int32 seconds)")
        return cls(sec=sec, nanosec=nanosec)

    def to_ns(self) -> int:
        return self.sec * NS_PER_S + self.nanosec


@dataclass(frozen=True)
class Header:
    """``std_msgs/Header``."""

    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass(frozen=True)
class Pose:
    """``geometry_msgs/Pose``: position (x, y, z) in metres and an orientation quaternion (x, y, z, w)."""

    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class MapMetaData:
    """``nav_msgs/MapMetaData``: cell size in metres, size in cells, pose of cell (0, 0)'s corner."""

    map_load_time: Time = field(default_factory=Time)
    resolution: float = 0.05
    width: int = 0
    height: int = 0
    origin: Pose = field(default_factory=Pose)


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """``nav_msgs/OccupancyGrid``; ``data`` is int8 (height, width), row = y index, values 0..100 or -1."""

    header: Header
    info: MapMetaData
    data: npt.NDArray[np.int8]

    def __post_init__(self) -> None:
        arr = np.asarray(self.data)
        if arr.dtype != np.int8 or arr.ndim != 2:
            raise InputError(f"OccupancyGrid.data must be int8 (H, W), got {arr.dtype} {arr.shape}")
        if arr.shape != (self.info.height, self.info.width):
            raise InputError(
                f"OccupancyGrid.data shape {arr.shape} != (info.height, info.width) = "
                f"({self.info.height}, {self.info.width})"
            )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, OccupancyGrid):
            return NotImplemented
        return (
            self.header == other.header and self.info == other.info and np.array_equal(self.data, other.data)
        )

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True)
class SpeedLimit:
    """``nav2_msgs/SpeedLimit``: ``speed_limit`` in percent of the maximum (``percentage``) or m/s; 0 = none."""

    header: Header = field(default_factory=Header)
    percentage: bool = True
    speed_limit: float = 0.0


# --- encoding ---------------------------------------------------------------------------------


def _write_time(w: CdrWriter, t: Time) -> None:
    w.int32(t.sec)
    w.uint32(t.nanosec)


def _write_header(w: CdrWriter, h: Header) -> None:
    _write_time(w, h.stamp)
    w.string(h.frame_id)


def _write_pose(w: CdrWriter, p: Pose) -> None:
    for v in p.position:
        w.float64(v)
    for v in p.orientation:
        w.float64(v)


def encode_header(header: Header) -> bytes:
    """CDR bytes (with encapsulation header) of a ``std_msgs/Header``."""
    w = CdrWriter()
    _write_header(w, header)
    return bytes(w)


def encode_occupancy_grid(msg: OccupancyGrid) -> bytes:
    """CDR bytes (with encapsulation header) of a ``nav_msgs/OccupancyGrid``."""
    w = CdrWriter()
    _write_header(w, msg.header)
    _write_time(w, msg.info.map_load_time)
    w.float32(msg.info.resolution)
    w.uint32(msg.info.width)
    w.uint32(msg.info.height)
    _write_pose(w, msg.info.origin)
    w.int8_sequence(msg.data)
    return bytes(w)


def encode_speed_limit(msg: SpeedLimit) -> bytes:
    """CDR bytes (with encapsulation header) of a ``nav2_msgs/SpeedLimit``."""
    w = CdrWriter()
    _write_header(w, msg.header)
    w.boolean(msg.percentage)
    w.float64(msg.speed_limit)
    return bytes(w)


# --- decoding ---------------------------------------------------------------------------------


def _read_time(r: CdrReader) -> Time:
    return Time(sec=r.int32(), nanosec=r.uint32())


def _read_header(r: CdrReader) -> Header:
    return Header(stamp=_read_time(r), frame_id=r.string())


def _read_pose(r: CdrReader) -> Pose:
    pos = (r.float64(), r.float64(), r.float64())
    ori = (r.float64(), r.float64(), r.float64(), r.float64())
    return Pose(position=pos, orientation=ori)


def decode_header(payload: bytes) -> Header:
    return _read_header(CdrReader(payload))


def decode_occupancy_grid(payload: bytes) -> OccupancyGrid:
    """Inverse of :func:`encode_occupancy_grid`; a malformed payload raises ``SchemaError``."""
    r = CdrReader(payload)
    header = _read_header(r)
    info = MapMetaData(
        map_load_time=_read_time(r),
        resolution=r.float32(),
        width=r.uint32(),
        height=r.uint32(),
        origin=_read_pose(r),
    )
    flat = r.int8_sequence()
    if flat.size != info.width * info.height:
        raise SchemaError(f"OccupancyGrid data has {flat.size} cells, info says {info.width} x {info.height}")
    return OccupancyGrid(header=header, info=info, data=flat.reshape(info.height, info.width))


def decode_speed_limit(payload: bytes) -> SpeedLimit:
    r = CdrReader(payload)
    return SpeedLimit(header=_read_header(r), percentage=r.boolean(), speed_limit=r.float64())


# --- costmap conversion ----------------------------------------------------------------------


# Nav2's costmap -> OccupancyGrid table (docs/design.md section 2), defined once beside the cost codes.
NAV2_COST_TO_OCCUPANCY: npt.NDArray[np.int8] = OCCUPANCY_GRID_TABLE


def occupancy_grid_from_costmap(
    costs: npt.NDArray[np.uint8],
    resolution_m: float,
    origin_xy_m: tuple[float, float],
    frame_id: str,
    stamp_ns: int,
) -> OccupancyGrid:
    """Wrap a Nav2-coded costmap (uint8 (H, W), row = y index, cell (0,0) at ``origin_xy_m``).

    The cost codes 0..255 become OccupancyGrid values with Nav2's own table, so a Nav2 costmap layer
    that subscribes the grid gets back the codes it would have computed (up to that table's rounding).
    """
    arr = np.asarray(costs)
    if arr.dtype != np.uint8 or arr.ndim != 2 or arr.size == 0:
        raise InputError(f"costs must be a non-empty uint8 (H, W) array, got {arr.dtype} {arr.shape}")
    if not np.isfinite(resolution_m) or resolution_m <= 0:
        raise InputError(f"resolution_m must be a positive finite number, got {resolution_m}")
    if not all(np.isfinite(origin_xy_m)):
        raise InputError(f"origin_xy_m must be finite, got {origin_xy_m}")
    stamp = Time.from_ns(stamp_ns)
    height, width = arr.shape
    return OccupancyGrid(
        header=Header(stamp=stamp, frame_id=frame_id),
        info=MapMetaData(
            map_load_time=stamp,
            resolution=float(np.float32(resolution_m)),  # the wire type is float32
            width=width,
            height=height,
            origin=Pose(position=(float(origin_xy_m[0]), float(origin_xy_m[1]), 0.0)),
        ),
        data=NAV2_COST_TO_OCCUPANCY[arr],
    )
