"""glareguard.ros.messages on rosbags: the bytes and hashes of the hand-written codec it replaced.

Until commit 237dd97 this file compared rosbags' CDR serialiser and RIHS01 hasher with the
hand-written ``glareguard.ros.cdr`` / ``glareguard.ros.typehash`` on every message type sent
(hypothesis, 200 examples per type, and the 240 x 240 bench grid); the values below are what the
hand-written ones produced there, so the wire stays byte-identical after they were deleted. Decoding
by independent implementations is in ``test_cdr_independent.py``, hashes against ros2-pyterfaces in
``test_typehash.py``.
"""

from __future__ import annotations

import hashlib
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from glareguard.errors import ConfigError
from glareguard.ros import messages as m

# Hand-written encoder output (00 01 00 00 = CDR little-endian).
GRID_HEX = (
    "000100000c00000007000000050000006f646f6d000000000c00000007000000cdcc4c3d0300000002000000"
    "00000000000018c0000000000000044000000000000000000000000000000000000000000000000000000000"
    "00000000000000000000f03f060000000001326364ff"
)
SPEED_HEX = "0001000005000000060000000a000000626173655f6c696e6b0001000000000000003e40"
SPEED_EMPTY_FRAME_HEX = "00010000070000000800000001000000000000000000000000000000"
BIG_GRID_SHA256 = "0ee2ba0a3d1fb30cae8859b8aaf6548e3ee66c53edc128dd463875b6a41272d3"  # 57,704 bytes

HASHES = {
    "builtin_interfaces/msg/Time": "RIHS01_b106235e25a4c5ed35098aa0a61a3ee9c9b18d197f398b0e4206cea9acf9c197",
    "geometry_msgs/msg/Point": "RIHS01_6963084842a9b04494d6b2941d11444708d892da2f4b09843b9c43f42a7f6881",
    "geometry_msgs/msg/Pose": "RIHS01_d501954e9476cea2996984e812054b68026ae0bfae789d9a10b23daf35cc90fa",
    "geometry_msgs/msg/Quaternion": "RIHS01_8a765f66778c8ff7c8ab94afcc590a2ed5325a1d9a076ffff38fbce36f458684",
    "nav2_msgs/msg/SpeedLimit": "RIHS01_83d8e4e842559f4d9a988b19d31b162216ec738536389f98438d1a166f91845a",
    "nav_msgs/msg/MapMetaData": "RIHS01_2772d4b2000ef2b35dbaeb80fd3946c1369f817fb4f75677d916d27c17d763c8",
    "nav_msgs/msg/OccupancyGrid": "RIHS01_8d348150c12913a31ee0ec170fbf25089e4745d17035792a1ba94d6f0bc0cfc7",
    "std_msgs/msg/Header": "RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01",
}


def test_grid_bytes() -> None:
    costs = np.array([[0, 1, 128], [253, 254, 255]], np.uint8)
    grid = m.occupancy_grid_from_costmap(costs, 0.05, (-6.0, 2.5), "odom", 12_000_000_007)
    assert m.encode_occupancy_grid(grid).hex() == GRID_HEX
    assert m.decode_occupancy_grid(bytes.fromhex(GRID_HEX)) == grid


def test_full_size_grid_bytes() -> None:
    costs = np.random.default_rng(0).integers(0, 256, size=(240, 240), dtype=np.uint8)
    grid = m.occupancy_grid_from_costmap(costs, 0.05, (-6.0, -6.0), "map", 1_700_000_000_000_000_000)
    raw = m.encode_occupancy_grid(grid)
    assert len(raw) == 57_704 and hashlib.sha256(raw).hexdigest() == BIG_GRID_SHA256


def test_speed_limit_bytes() -> None:
    msg = m.SpeedLimit(m.Header(m.Time(5, 6), "base_link"), True, 30.0)
    assert m.encode_speed_limit(msg).hex() == SPEED_HEX
    empty = m.SpeedLimit(m.Header(m.Time(7, 8), ""), False, 0.0)
    assert m.encode_speed_limit(empty).hex() == SPEED_EMPTY_FRAME_HEX
    assert m.decode_speed_limit(bytes.fromhex(SPEED_EMPTY_FRAME_HEX)) == empty


@pytest.mark.parametrize(("name", "expected"), sorted(HASHES.items()))
def test_type_hashes(name: str, expected: str) -> None:
    assert m.type_hash(name) == expected


def test_humble_store_gives_the_same_bytes() -> None:
    """ros.distro humble changes the key's hash part only: Humble's definitions of these types are the same."""
    from rosbags.typesys import Stores, get_typestore

    jazzy, humble = m.typestore(), get_typestore(Stores.ROS2_HUMBLE)
    for name in ("nav_msgs/msg/OccupancyGrid", "std_msgs/msg/Header"):
        assert humble.fielddefs[name] == jazzy.fielddefs[name]
    msg = humble.deserialize_cdr(bytes.fromhex(GRID_HEX), "nav_msgs/msg/OccupancyGrid")
    assert (
        bytes(humble.serialize_cdr(msg, "nav_msgs/msg/OccupancyGrid", little_endian=True)).hex() == GRID_HEX
    )


frames = st.text(max_size=20).filter(lambda s: "\x00" not in s)
finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


@settings(max_examples=60, deadline=None)
@given(
    h=st.integers(1, 30),
    w=st.integers(1, 30),
    seed=st.integers(0, 2**32 - 1),
    frame=frames,
    stamp_ns=st.integers(0, 2**31 * 10**9 - 1),
    origin=st.tuples(finite, finite),
    percentage=st.booleans(),
    limit=finite,
)
def test_roundtrips(
    h: int,
    w: int,
    seed: int,
    frame: str,
    stamp_ns: int,
    origin: tuple[float, float],
    percentage: bool,
    limit: float,
) -> None:
    costs = np.random.default_rng(seed).integers(0, 256, size=(h, w), dtype=np.uint8)
    grid = m.occupancy_grid_from_costmap(costs, 0.05, origin, frame, stamp_ns)
    raw = m.encode_occupancy_grid(grid)
    decoded = m.decode_occupancy_grid(raw)
    assert decoded == grid and decoded.data.flags.writeable
    header = m.Header(m.Time.from_ns(stamp_ns), frame)
    assert m.decode_header(m.encode_header(header)) == header
    limit_msg = m.SpeedLimit(header, percentage, limit)
    assert m.decode_speed_limit(m.encode_speed_limit(limit_msg)) == limit_msg


def test_nul_in_frame_id_is_refused() -> None:
    from glareguard.errors import SchemaError

    with pytest.raises(SchemaError, match="NUL"):
        m.encode_speed_limit(m.SpeedLimit(m.Header(frame_id="a\x00b")))


def test_without_rosbags_the_error_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    m.typestore.cache_clear()
    monkeypatch.setitem(sys.modules, "rosbags.typesys", None)
    try:
        with pytest.raises(ConfigError, match=r"pip install 'glareguard\[ros\]'"):
            m.type_hash("nav_msgs/msg/OccupancyGrid")
    finally:
        m.typestore.cache_clear()
