"""The wire messages: one pydantic model per message, each with a common header.

Shapes and dtypes are checked here, so a message that validates is safe to hand to a pure core:

- ``RgbdFrame``: ``depth`` (H, W) uint16 in ``1/depth_scale`` metres (0 = no measurement) or float32
  metres, ``rgb`` (H, W, 3) uint8 or absent, ``T_world_camera`` (4, 4) float64 rigid.
- ``ReliabilityMap``: ``reliability`` (H, W) uint8 (value/255) or uint16 (value/65535).
- ``Costmap``: ``occupancy`` (rows, cols) int8 OccupancyGrid values (-1, 0..100) and ``costs`` uint8 Nav2
  codes, row = y index, col = x index, cell (0, 0) at ``origin_xy_m``.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Literal

import numpy as np
import numpy.typing as npt
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from glareguard.camera import CAMERA_ID_PATTERN, Intrinsics, check_pose
from glareguard.errors import InputError
from glareguard.schemas.arrays import WireArray

SCHEMA_VERSION = 1
ROBOT_ID_PATTERN = r"^[A-Za-z0-9_\-]{1,64}$"
# frames and maps carry a camera id (glareguard.camera.CAMERA_ID_PATTERN); seq counts per camera
DEFAULT_CAMERA_ID = "front"
MAX_COVERS_FRAMES = 8  # a map older than a few frame periods gates the wrong pixels (fusion reuse bounds)
# Every service that heartbeats on the wire (glareguard.launch.registry declares how each one runs).
SERVICE_NAMES = ("source", "reliability", "fusion", "monitor", "compactor", "ros")


class _Message(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, arbitrary_types_allowed=True)


class Header(_Message):
    """Common header: who sent it, which frame it belongs to, when that frame was captured."""

    robot_id: str = Field(pattern=ROBOT_ID_PATTERN, description="robot the message belongs to")
    seq: int = Field(ge=0, description="sequence number of the source frame (heartbeats: their own count)")
    stamp_ns: int = Field(ge=0, description="capture time of the source frame, ns since the Unix epoch")
    timings_ms: dict[str, float] = Field(
        default_factory=dict, description="per-stage durations in ms, e.g. reliability.infer, fusion.update"
    )
    schema_version: int = Field(default=SCHEMA_VERSION, description="wire schema version")

    @field_validator("schema_version")
    @classmethod
    def _version(cls, v: int) -> int:
        if v != SCHEMA_VERSION:
            raise ValueError(f"schema version {v} is not supported (this build speaks {SCHEMA_VERSION})")
        return v

    @field_validator("timings_ms")
    @classmethod
    def _timings(cls, v: dict[str, float]) -> dict[str, float]:
        for key, ms in v.items():
            if not math.isfinite(ms) or ms < 0:
                raise ValueError(f"timing {key!r} must be a finite non-negative number, got {ms}")
        return v

    def with_timings(self, **stages: float) -> Header:
        """A copy with ``stages`` (dots written as ``__``) added to ``timings_ms``."""
        merged = dict(self.timings_ms)
        merged.update({k.replace("__", "."): float(v) for k, v in stages.items()})
        return self.model_copy(update={"timings_ms": merged})


def quantise_depth(depth_m: npt.NDArray[np.float32], depth_scale: float) -> npt.NDArray[np.uint16]:
    """float32 metres -> uint16 units of ``1 / depth_scale`` m, rounded half up; NaN, negative and
    values past 65535 units -> 0 (no measurement)."""
    with np.errstate(over="ignore", invalid="ignore"):  # huge values overflow to inf: dropped below
        scaled = np.asarray(depth_m, dtype=np.float32) * np.float32(depth_scale)
    # NaN compares false, so it lands in the 0 (no measurement) branch with negatives and overflow
    keep = (scaled >= 0) & (scaled <= 65535)
    units: npt.NDArray[np.uint16] = np.where(keep, scaled + np.float32(0.5), np.float32(0)).astype(np.uint16)
    return units


class CameraInfo(_Message):
    """Pinhole intrinsics of the depth image (pixels)."""

    width: int = Field(gt=0)
    height: int = Field(gt=0)
    fx: float = Field(gt=0, allow_inf_nan=False)
    fy: float = Field(gt=0, allow_inf_nan=False)
    cx: float = Field(allow_inf_nan=False)
    cy: float = Field(allow_inf_nan=False)

    @classmethod
    def from_intrinsics(cls, k: Intrinsics) -> CameraInfo:
        return cls(width=k.width, height=k.height, fx=k.fx, fy=k.fy, cx=k.cx, cy=k.cy)


def _check_2d(
    arr: npt.NDArray[Any], name: str, dtypes: tuple[str, ...], shape: tuple[int, int] | None
) -> None:
    if arr.ndim != 2:
        raise ValueError(f"{name} must be 2-D, got shape {arr.shape}")
    if arr.dtype.name not in dtypes:
        raise ValueError(f"{name} must have dtype {' or '.join(dtypes)}, got {arr.dtype.name}")
    if shape is not None and arr.shape != shape:
        raise ValueError(f"{name} has shape {arr.shape}, expected {shape}")


class RgbdFrame(_Message):
    """One RGB-D frame with its camera model and pose."""

    TYPE: ClassVar[str] = "RgbdFrame"
    header: Header
    camera_id: str = Field(
        default=DEFAULT_CAMERA_ID,
        pattern=CAMERA_ID_PATTERN,
        description="camera of the robot's rig that took the frame; header.seq counts per camera",
    )
    camera: CameraInfo
    depth_scale: float = Field(gt=0, allow_inf_nan=False, description="uint16 depth units per metre")
    depth: WireArray = Field(description="(H, W) uint16 depth units or float32 metres; 0 = no measurement")
    rgb: WireArray | None = Field(default=None, description="(H, W, 3) uint8, optional")
    T_world_camera: WireArray = Field(description="(4, 4) float64 camera pose in the world frame")

    @model_validator(mode="after")
    def _shapes(self) -> RgbdFrame:
        hw = (self.camera.height, self.camera.width)
        _check_2d(self.depth, "depth", ("uint16", "float32"), hw)
        if self.depth.dtype == np.float32 and (
            not np.all(np.isfinite(self.depth)) or bool(np.any(self.depth < 0))
        ):
            raise ValueError("float32 depth must be finite and non-negative")
        if self.rgb is not None and (self.rgb.shape != (*hw, 3) or self.rgb.dtype != np.uint8):
            raise ValueError(f"rgb must be uint8 of shape {(*hw, 3)}, got {self.rgb.dtype} {self.rgb.shape}")
        if self.T_world_camera.dtype != np.float64:
            raise ValueError(f"T_world_camera must be float64, got {self.T_world_camera.dtype}")
        try:
            check_pose(self.T_world_camera)
        except InputError as exc:
            raise ValueError(str(exc)) from exc
        return self

    @classmethod
    def from_metres(
        cls,
        header: Header,
        intrinsics: Intrinsics,
        depth_m: npt.NDArray[np.float32],
        T_world_camera: npt.NDArray[np.float64],
        rgb: npt.NDArray[np.uint8] | None = None,
        camera_id: str = DEFAULT_CAMERA_ID,
    ) -> RgbdFrame:
        """Quantise float32 metres to uint16 at ``intrinsics.depth_scale`` (``quantise_depth``)."""
        return cls.from_units(
            header,
            intrinsics,
            quantise_depth(depth_m, intrinsics.depth_scale),
            T_world_camera,
            rgb,
            camera_id,
        )

    @classmethod
    def from_units(
        cls,
        header: Header,
        intrinsics: Intrinsics,
        depth_units: npt.NDArray[np.uint16],
        T_world_camera: npt.NDArray[np.float64],
        rgb: npt.NDArray[np.uint8] | None = None,
        camera_id: str = DEFAULT_CAMERA_ID,
    ) -> RgbdFrame:
        """A frame from uint16 depth already in ``1 / intrinsics.depth_scale`` metres (a sensor's own)."""
        return cls(
            header=header,
            camera_id=camera_id,
            camera=CameraInfo.from_intrinsics(intrinsics),
            depth_scale=intrinsics.depth_scale,
            depth=depth_units,
            rgb=rgb,
            T_world_camera=np.asarray(T_world_camera, dtype=np.float64),
        )

    def depth_m(self) -> npt.NDArray[np.float32]:
        """Depth in float32 metres, (H, W), 0.0 = no measurement."""
        if self.depth.dtype == np.float32:
            return np.array(self.depth, dtype=np.float32)
        out = self.depth.astype(np.float32)
        out *= np.float32(1.0 / self.depth_scale)
        return out

    def intrinsics(self) -> Intrinsics:
        c = self.camera
        return Intrinsics(
            width=c.width, height=c.height, fx=c.fx, fy=c.fy, cx=c.cx, cy=c.cy, depth_scale=self.depth_scale
        )


class ReliabilityMap(_Message):
    """Per-pixel depth reliability for the frame with the same ``header.seq``, quantised."""

    TYPE: ClassVar[str] = "ReliabilityMap"
    header: Header
    camera_id: str = Field(
        default=DEFAULT_CAMERA_ID,
        pattern=CAMERA_ID_PATTERN,
        description="camera of the frame this map belongs to (that frame's camera_id and header.seq)",
    )
    reliability: WireArray = Field(description="(H, W) uint8 (R = v/255) or uint16 (R = v/65535)")
    model_id: str = Field(min_length=1, max_length=200)
    tau_r: float = Field(
        ge=0.0, le=1.0, allow_inf_nan=False, description="reliability gate tau_R of the model"
    )
    skipped_frames: int = Field(
        default=0, ge=0, description="frames skipped so far because the service was behind"
    )
    covers_frames: int = Field(
        default=1,
        ge=1,
        le=MAX_COVERS_FRAMES,
        description="this map is its camera's map for frames header.seq .. header.seq + covers_frames - 1: "
        "the service computes no map for the next covers_frames - 1 frames (its frame_stride), so a "
        "consumer need not wait for them and may reuse this one within its own bounds",
    )

    @model_validator(mode="after")
    def _shapes(self) -> ReliabilityMap:
        _check_2d(self.reliability, "reliability", ("uint8", "uint16"), None)
        return self

    @classmethod
    def quantise(
        cls,
        header: Header,
        reliability: npt.NDArray[np.float32],
        model_id: str,
        tau_r: float,
        bits: Literal[8, 16] = 8,
        skipped_frames: int = 0,
        camera_id: str = DEFAULT_CAMERA_ID,
        covers_frames: int = 1,
    ) -> ReliabilityMap:
        """Quantise float reliability in [0, 1] (clipped, NaN -> 0, rounded half up) to uint8 or uint16."""
        top = 255.0 if bits == 8 else 65535.0
        scaled = np.asarray(reliability, dtype=np.float32) * np.float32(top)
        scaled += np.float32(0.5)  # round half up (cheaper than np.rint here)
        np.clip(scaled, 0.0, top + 0.5, out=scaled)  # NaN stays NaN ...
        scaled[np.isnan(scaled)] = 0.0  # ... and becomes 0 (unreliable)
        q = scaled.astype(np.uint8 if bits == 8 else np.uint16)
        return cls(
            header=header,
            camera_id=camera_id,
            reliability=q,
            model_id=model_id,
            tau_r=tau_r,
            skipped_frames=skipped_frames,
            covers_frames=covers_frames,
        )

    def to_float(self) -> npt.NDArray[np.float32]:
        """Reliability as float32 (H, W) in [0, 1]."""
        out = self.reliability.astype(np.float32)
        out *= np.float32(1.0 / (255.0 if self.reliability.dtype == np.uint8 else 65535.0))
        return out


class Costmap(_Message):
    """The local costmap after a fused frame (hysteresis occupancy and inflated Nav2 costs)."""

    TYPE: ClassVar[str] = "Costmap"
    header: Header
    camera_id: str = Field(
        default=DEFAULT_CAMERA_ID,
        pattern=CAMERA_ID_PATTERN,
        description="camera whose frame (header.seq, counted per camera) this costmap folded in last",
    )
    frame_id: str = Field(default="world", description="frame of origin_xy_m (world x-y plane)")
    resolution_m: float = Field(gt=0, allow_inf_nan=False)
    origin_xy_m: tuple[float, float] = Field(description="world x, y of the outer corner of cell (0, 0)")
    occupancy: WireArray = Field(description="(rows, cols) int8 OccupancyGrid: -1 unknown, 0..100")
    costs: WireArray = Field(description="(rows, cols) uint8 Nav2 costs: 0 free .. 254 lethal, 255 unknown")
    method: str = Field(
        description="fusion method that produced this map, e.g. drm_rgf, or validity_gating for a frame "
        "that drm_rgf fused without a reliability map (late, or in fallback)"
    )
    gated: bool = Field(
        default=True,
        description="false when the frame was fused without the method's reliability gate (drm_rgf "
        "without a DRM-Net map: validity gating only); such a map is not what the method claims",
    )
    reliability_seq: int | None = Field(
        default=None,
        ge=0,
        description="header.seq of the frame whose reliability map gated this one: header.seq itself "
        "for its own map, another frame's (fusion's overload rule reused that map) otherwise; null when "
        "no map gated it (ungated, or a method that uses none)",
    )
    reliability_offset_ms: float | None = Field(
        default=None,
        ge=0,
        allow_inf_nan=False,
        description="capture-time distance (ms) between this frame and the frame of the reliability map "
        "that gated it: 0 for its own map, > 0 for a reused one; null when no map gated it",
    )
    robot_pose: tuple[float, float, float] | None = Field(
        default=None,
        description="camera x, y (m) and heading yaw (rad, from +x towards +y) in frame_id at the fused frame",
    )
    fallback: bool = Field(
        default=False,
        description="true while fusion is in fallback: no reliability map for reliability_timeout_s",
    )
    low_reliability_ratio: float = Field(ge=0.0, le=1.0, allow_inf_nan=False)
    degraded: bool = Field(description="degraded sensing mode (smoothed ratio with on/off hysteresis)")

    @field_validator("origin_xy_m")
    @classmethod
    def _origin(cls, v: tuple[float, float]) -> tuple[float, float]:
        if not all(math.isfinite(x) for x in v):
            raise ValueError("origin_xy_m must be finite")
        return v

    @field_validator("robot_pose")
    @classmethod
    def _pose(cls, v: tuple[float, float, float] | None) -> tuple[float, float, float] | None:
        if v is not None and not all(math.isfinite(x) for x in v):
            raise ValueError("robot_pose must be finite")
        return v

    @model_validator(mode="after")
    def _shapes(self) -> Costmap:
        if (self.reliability_seq is None) != (self.reliability_offset_ms is None):
            raise ValueError("reliability_seq and reliability_offset_ms are both set or both null")
        if not self.gated and self.reliability_seq is not None:
            raise ValueError("an ungated costmap has no reliability map (reliability_seq must be null)")
        _check_2d(self.occupancy, "occupancy", ("int8",), None)
        _check_2d(self.costs, "costs", ("uint8",), self.occupancy.shape)
        if self.occupancy.size and (int(self.occupancy.min()) < -1 or int(self.occupancy.max()) > 100):
            raise ValueError("occupancy values must lie in -1..100")
        return self

    @property
    def shape(self) -> tuple[int, int]:
        rows, cols = self.occupancy.shape
        return (int(rows), int(cols))

    @property
    def reused_map(self) -> bool:
        """Gated by another frame's reliability map (fusion's overload rule), not its own frame's."""
        return self.reliability_seq is not None and self.reliability_seq != self.header.seq


SlowdownReason = Literal["clear", "low_reliability", "ungated_frames", "reliability_stale"]
ServiceState = Literal["starting", "ok", "degraded", "fallback", "error", "stopping"]


class Heartbeat(_Message):
    """Periodic service status; the monitor judges freshness from its arrival time."""

    TYPE: ClassVar[str] = "Heartbeat"
    header: Header
    service: str = Field(pattern=r"^[a-z][a-z0-9_\-]{0,31}$")
    state: ServiceState
    mode: str = Field(
        default="", description="service-specific mode, e.g. drm_rgf or fallback:validity_gating"
    )
    detail: str = Field(default="", max_length=2000)
    pid: int = Field(ge=0)
    uptime_s: float = Field(ge=0, allow_inf_nan=False)
    period_s: float = Field(gt=0, allow_inf_nan=False, description="interval to the next heartbeat")
    counters: dict[str, int] = Field(default_factory=dict, description="monotonic counters, e.g. frames_in")


class SlowdownTrigger(_Message):
    """Slow-down request from the fusion service (degraded sensing or missing reliability)."""

    TYPE: ClassVar[str] = "SlowdownTrigger"
    header: Header
    active: bool
    reason: SlowdownReason = Field(
        description="the most severe active cause: reliability_stale (no maps: fallback), ungated_frames "
        "(too many recent frames fused without the reliability gate), low_reliability (degraded mode)"
    )
    ratio: float = Field(
        ge=0.0, le=1.0, allow_inf_nan=False, description="smoothed low-reliability pixel ratio"
    )
    ungated_share: float = Field(
        default=0.0,
        ge=0.0,
        le=1.0,
        allow_inf_nan=False,
        description="share of the costmaps of the last second that were fused without the reliability gate",
    )
    on_threshold: float = Field(ge=0.0, le=1.0, allow_inf_nan=False)
    off_threshold: float = Field(ge=0.0, le=1.0, allow_inf_nan=False)


MESSAGE_TYPES: dict[str, type[_Message]] = {
    m.TYPE: m for m in (RgbdFrame, ReliabilityMap, Costmap, Heartbeat, SlowdownTrigger)
}
