"""rosbags' CDR serialiser and RIHS01 hasher (glareguard.ros.messages) against the hand-written ones.

The hand-written codec (``glareguard.ros.cdr`` with the writers below, copied from the previous
``glareguard.ros.messages``) and hasher (``glareguard.ros.typehash``) are the reference here: every
message type glareguard sends must give the same bytes, every payload the same message, every type
the same hash, before the hand-written ones go.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from glareguard.ros import messages as m
from glareguard.ros import typehash
from glareguard.ros.cdr import CdrReader, CdrWriter


def _old_time(w: CdrWriter, t: m.Time) -> None:
    w.int32(t.sec)
    w.uint32(t.nanosec)


def _old_header(w: CdrWriter, h: m.Header) -> None:
    _old_time(w, h.stamp)
    w.string(h.frame_id)


def old_encode_header(h: m.Header) -> bytes:
    w = CdrWriter()
    _old_header(w, h)
    return bytes(w)


def old_encode_grid(msg: m.OccupancyGrid) -> bytes:
    w = CdrWriter()
    _old_header(w, msg.header)
    _old_time(w, msg.info.map_load_time)
    w.float32(msg.info.resolution)
    w.uint32(msg.info.width)
    w.uint32(msg.info.height)
    for v in (*msg.info.origin.position, *msg.info.origin.orientation):
        w.float64(v)
    w.int8_sequence(msg.data)
    return bytes(w)


def old_encode_speed(msg: m.SpeedLimit) -> bytes:
    w = CdrWriter()
    _old_header(w, msg.header)
    w.boolean(msg.percentage)
    w.float64(msg.speed_limit)
    return bytes(w)


def old_decode_grid(payload: bytes) -> m.OccupancyGrid:
    r = CdrReader(payload)
    header = m.Header(m.Time(r.int32(), r.uint32()), r.string())
    info = m.MapMetaData(
        map_load_time=m.Time(r.int32(), r.uint32()),
        resolution=r.float32(),
        width=r.uint32(),
        height=r.uint32(),
        origin=m.Pose(
            (r.float64(), r.float64(), r.float64()), (r.float64(), r.float64(), r.float64(), r.float64())
        ),
    )
    return m.OccupancyGrid(header, info, r.int8_sequence().reshape(info.height, info.width))


def old_decode_speed(payload: bytes) -> m.SpeedLimit:
    r = CdrReader(payload)
    header = m.Header(m.Time(r.int32(), r.uint32()), r.string())
    return m.SpeedLimit(header, r.boolean(), r.float64())


frames = st.text(max_size=20).filter(lambda s: "\x00" not in s)
stamps = st.integers(0, 2**31 * 10**9 - 1)
finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


@settings(max_examples=200, deadline=None)
@given(
    h=st.integers(1, 40),
    w=st.integers(1, 40),
    seed=st.integers(0, 2**32 - 1),
    frame=frames,
    stamp_ns=stamps,
    resolution=st.floats(0.0625, 8.0, width=32),
    origin=st.tuples(finite, finite),
)
def test_occupancy_grid_bytes_and_decode_match(
    h: int, w: int, seed: int, frame: str, stamp_ns: int, resolution: float, origin: tuple[float, float]
) -> None:
    costs = np.random.default_rng(seed).integers(0, 256, size=(h, w), dtype=np.uint8)
    grid = m.occupancy_grid_from_costmap(costs, resolution, origin, frame, stamp_ns)
    raw = m.encode_occupancy_grid(grid)
    assert raw == old_encode_grid(grid)
    assert m.decode_occupancy_grid(raw) == old_decode_grid(raw) == grid


@settings(max_examples=200, deadline=None)
@given(frame=frames, stamp_ns=stamps, percentage=st.booleans(), limit=finite)
def test_speed_limit_and_header_bytes_and_decode_match(
    frame: str, stamp_ns: int, percentage: bool, limit: float
) -> None:
    header = m.Header(m.Time.from_ns(stamp_ns), frame)
    msg = m.SpeedLimit(header, percentage, limit)
    raw = m.encode_speed_limit(msg)
    assert raw == old_encode_speed(msg)
    assert m.decode_speed_limit(raw) == old_decode_speed(raw) == msg
    assert m.encode_header(header) == old_encode_header(header)
    assert m.decode_header(m.encode_header(header)) == header


def test_full_size_grid_matches() -> None:
    costs = np.random.default_rng(0).integers(0, 256, size=(240, 240), dtype=np.uint8)
    grid = m.occupancy_grid_from_costmap(costs, 0.05, (-6.0, -6.0), "map", 1_700_000_000_000_000_000)
    assert m.encode_occupancy_grid(grid) == old_encode_grid(grid)


@pytest.mark.parametrize("name", sorted(typehash.MESSAGE_DEFINITIONS))
def test_type_hashes_match(name: str) -> None:
    assert m.type_hash(name) == typehash.type_hash(name)
