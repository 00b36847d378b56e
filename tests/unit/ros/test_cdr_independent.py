"""Our CDR bytes decoded by an independent implementation (pycdr2, the IDL layer of Cyclone DDS).

No ``from __future__ import annotations`` here: pycdr2 resolves the field annotations at runtime.
"""

from dataclasses import dataclass, field

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pycdr2 import IdlStruct
from pycdr2.types import float32, float64, int8, int32, sequence, uint32

from glareguard.errors import InputError, SchemaError
from glareguard.ros import messages as m


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
    w: float64 = 1.0


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


@dataclass
class MapMetaData(IdlStruct, typename="nav_msgs::msg::dds_::MapMetaData_"):
    map_load_time: Time = field(default_factory=Time)
    resolution: float32 = 0.0
    width: uint32 = 0
    height: uint32 = 0
    origin: Pose = field(default_factory=Pose)


@dataclass
class OccupancyGrid(IdlStruct, typename="nav_msgs::msg::dds_::OccupancyGrid_"):
    header: Header = field(default_factory=Header)
    info: MapMetaData = field(default_factory=MapMetaData)
    data: sequence[int8] = field(default_factory=list)  # type: ignore[type-arg,assignment]


@dataclass
class SpeedLimit(IdlStruct, typename="nav2_msgs::msg::dds_::SpeedLimit_"):
    header: Header = field(default_factory=Header)
    percentage: bool = False
    speed_limit: float64 = 0.0


def test_header_bytes_by_hand() -> None:
    raw = m.encode_header(m.Header(m.Time(sec=1, nanosec=2), "map"))
    # encapsulation CDR_LE, int32 1, uint32 2, uint32 len 4 ("map\0").
    assert raw == bytes.fromhex("00010000010000000200000004000000") + b"map\x00"
    theirs = Header.deserialize(raw)
    assert theirs.stamp.sec == 1 and theirs.stamp.nanosec == 2 and theirs.frame_id == "map"


def test_occupancy_grid_decodes_with_pycdr2() -> None:
    costs = np.array([[0, 1, 128, 252], [253, 254, 255, 0], [0, 0, 0, 254]], dtype=np.uint8)
    ours = m.occupancy_grid_from_costmap(costs, 0.05, (-6.0, 2.5), "odom", 12_000_000_007)
    theirs = OccupancyGrid.deserialize(m.encode_occupancy_grid(ours))
    assert theirs.header.stamp.sec == 12 and theirs.header.stamp.nanosec == 7
    assert theirs.header.frame_id == "odom"
    assert theirs.info.width == 4 and theirs.info.height == 3
    assert theirs.info.resolution == pytest.approx(0.05, abs=1e-8)
    assert (theirs.info.origin.position.x, theirs.info.origin.position.y) == (-6.0, 2.5)
    assert theirs.info.origin.orientation.w == 1.0
    # Row-major, row = y: Nav2 codes -> 0, 1, 1 + 97*127//251 = 50, 98 / 99, 100, -1, 0 / ... 100.
    assert theirs.data == [0, 1, 50, 98, 99, 100, -1, 0, 0, 0, 0, 100]


def test_pycdr2_bytes_decode_with_ours() -> None:
    theirs = OccupancyGrid(
        header=Header(Time(3, 4), "map"),
        info=MapMetaData(Time(3, 4), 0.1, 2, 1, Pose(Point(1.0, 2.0, 0.0), Quaternion(0, 0, 0, 1))),
        data=[100, -1],  # type: ignore[arg-type]
    )
    ours = m.decode_occupancy_grid(theirs.serialize())
    assert ours.header == m.Header(m.Time(3, 4), "map")
    assert ours.info.origin.position == (1.0, 2.0, 0.0)
    assert ours.data.tolist() == [[100, -1]]


def test_speed_limit_decodes_with_pycdr2() -> None:
    ours = m.SpeedLimit(m.Header(m.Time(5, 6), "base_link"), percentage=True, speed_limit=30.0)
    raw = m.encode_speed_limit(ours)
    theirs = SpeedLimit.deserialize(raw)
    assert theirs.percentage is True and theirs.speed_limit == 30.0 and theirs.header.frame_id == "base_link"
    assert m.decode_speed_limit(SpeedLimit(Header(Time(5, 6), "base_link"), True, 30.0).serialize()) == ours


@settings(max_examples=40, deadline=None)
@given(
    h=st.integers(1, 9),
    w=st.integers(1, 9),
    seed=st.integers(0, 2**32 - 1),
    frame=st.text(st.characters(min_codepoint=33, max_codepoint=126), max_size=12),
    stamp_ns=st.integers(0, 2**31 * 10**9 - 1),
)
def test_roundtrip_and_pycdr2_agree(h: int, w: int, seed: int, frame: str, stamp_ns: int) -> None:
    costs = np.random.default_rng(seed).integers(0, 256, size=(h, w), dtype=np.uint8)
    ours = m.occupancy_grid_from_costmap(costs, 0.05, (0.5, -0.5), frame, stamp_ns)
    raw = m.encode_occupancy_grid(ours)
    assert m.decode_occupancy_grid(raw) == ours
    theirs = OccupancyGrid.deserialize(raw)
    assert theirs.data == ours.data.reshape(-1).tolist()
    assert theirs.header.frame_id == frame
    assert theirs.header.stamp.sec * 10**9 + theirs.header.stamp.nanosec == stamp_ns


def test_nav2_cost_table_by_hand() -> None:
    lut = m.NAV2_COST_TO_OCCUPANCY
    assert [int(lut[v]) for v in (0, 1, 2, 127, 251, 252, 253, 254, 255)] == [
        0,
        1,
        1,
        49,
        97,
        98,
        99,
        100,
        -1,
    ]


@pytest.mark.parametrize(
    "costs",
    [
        np.zeros((3, 3), np.int16),
        np.zeros((3,), np.uint8),
        np.zeros((0, 4), np.uint8),
        np.zeros((2, 2, 2), np.uint8),
    ],
)
def test_bad_costmaps(costs: np.ndarray) -> None:
    with pytest.raises(InputError):
        m.occupancy_grid_from_costmap(costs, 0.05, (0.0, 0.0), "map", 0)


@pytest.mark.parametrize("resolution", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_resolution(resolution: float) -> None:
    with pytest.raises(InputError):
        m.occupancy_grid_from_costmap(np.zeros((2, 2), np.uint8), resolution, (0.0, 0.0), "map", 0)


def test_bad_payloads() -> None:
    raw = m.encode_occupancy_grid(
        m.occupancy_grid_from_costmap(np.zeros((2, 2), np.uint8), 0.05, (0, 0), "m", 0)
    )
    with pytest.raises(SchemaError, match="truncated"):
        m.decode_occupancy_grid(raw[:-1])
    with pytest.raises(SchemaError, match="encapsulation"):
        m.decode_occupancy_grid(b"\x00\x07\x00\x00" + raw[4:])
    with pytest.raises(SchemaError):
        m.decode_header(b"\x00")
    with pytest.raises(InputError):
        m.OccupancyGrid(m.Header(), m.MapMetaData(width=2, height=2), np.zeros((2, 3), np.int8))
    with pytest.raises(InputError):
        m.Time.from_ns(-1)


def test_big_endian_payload_is_read() -> None:
    # pycdr2 can write big-endian CDR (encapsulation 00 00); ROS peers on BE hosts would.
    from pycdr2 import Endianness  # type: ignore[attr-defined]

    raw = SpeedLimit(Header(Time(1, 2), "x"), False, 1.5).serialize(endianness=Endianness.Big)
    assert raw[:2] == b"\x00\x00"
    assert m.decode_speed_limit(raw) == m.SpeedLimit(m.Header(m.Time(1, 2), "x"), False, 1.5)


def test_rosbags_serialises_the_same_bytes() -> None:
    """rosbags' messages built by hand (a fresh Jazzy store) serialise to what our dataclasses encode to."""
    from rosbags.typesys import Stores, get_typestore

    ours = m.occupancy_grid_from_costmap(
        np.array([[0, 254, 255]], np.uint8), 0.05, (-1.0, 2.0), "map", 3_000_000_004
    )
    ts = get_typestore(Stores.ROS2_JAZZY)
    t = ts.types
    stamp = t["builtin_interfaces/msg/Time"](sec=3, nanosec=4)
    theirs = t["nav_msgs/msg/OccupancyGrid"](
        header=t["std_msgs/msg/Header"](stamp=stamp, frame_id="map"),
        info=t["nav_msgs/msg/MapMetaData"](
            map_load_time=stamp,
            resolution=ours.info.resolution,
            width=3,
            height=1,
            origin=t["geometry_msgs/msg/Pose"](
                position=t["geometry_msgs/msg/Point"](x=-1.0, y=2.0, z=0.0),
                orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
            ),
        ),
        data=np.array([0, 100, -1], np.int8),
    )
    assert bytes(ts.serialize_cdr(theirs, "nav_msgs/msg/OccupancyGrid")) == m.encode_occupancy_grid(ours)
    # nav2_msgs is not in rosbags' type store: register it from its .msg text.
    from rosbags.typesys import get_types_from_msg

    if "nav2_msgs/msg/SpeedLimit" not in t:
        ts.register(
            get_types_from_msg(
                "std_msgs/Header header\nbool percentage\nfloat64 speed_limit", "nav2_msgs/msg/SpeedLimit"
            )
        )
    sl = ts.types["nav2_msgs/msg/SpeedLimit"]
    raw = ts.serialize_cdr(
        sl(header=t["std_msgs/msg/Header"](stamp=stamp, frame_id="b"), percentage=True, speed_limit=30.0),
        "nav2_msgs/msg/SpeedLimit",
    )
    assert bytes(raw) == m.encode_speed_limit(m.SpeedLimit(m.Header(m.Time(3, 4), "b"), True, 30.0))
