"""Round trips and every rejection path of the msgpack codec."""

from __future__ import annotations

from typing import Any

import msgpack
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from glareguard.camera import Intrinsics
from glareguard.errors import SchemaError
from glareguard.schemas import (
    Costmap,
    Header,
    Heartbeat,
    ReliabilityMap,
    RgbdFrame,
    SlowdownTrigger,
    decode,
    encode,
)
from glareguard.schemas.codec import peek

K = Intrinsics(width=8, height=6, fx=5.0, fy=5.0, cx=4.0, cy=3.0, depth_scale=1000.0)


def header(seq: int = 7) -> Header:
    return Header(robot_id="bot-1", seq=seq, stamp_ns=1_700_000_000_000_000_000, timings_ms={"a.b": 1.5})


def frame(seq: int = 7) -> RgbdFrame:
    depth = np.linspace(0.0, 3.0, 48, dtype=np.float32).reshape(6, 8)
    rgb = np.arange(6 * 8 * 3, dtype=np.uint8).reshape(6, 8, 3)
    pose = np.eye(4)
    pose[:3, 3] = [1.0, 2.0, 0.3]
    return RgbdFrame.from_metres(header(seq), K, depth, pose, rgb)


def costmap() -> Costmap:
    occ = np.array([[-1, 0, 100], [50, 99, 1]], dtype=np.int8)
    costs = np.array([[255, 0, 254], [128, 253, 1]], dtype=np.uint8)
    return Costmap(
        header=header(),
        resolution_m=0.05,
        origin_xy_m=(-6.0, -6.0),
        occupancy=occ,
        costs=costs,
        method="drm_rgf",
        low_reliability_ratio=0.25,
        degraded=False,
    )


def test_frame_round_trip_quantises_depth_to_millimetres() -> None:
    f = frame()
    g = decode(encode(f), RgbdFrame)
    assert g.header == f.header
    assert g.depth.dtype == np.uint16
    # 3.0 m at 1000 units/m is 3000 units; metres come back within half a unit
    assert int(g.depth[5, 7]) == 3000
    np.testing.assert_allclose(g.depth_m(), np.linspace(0.0, 3.0, 48).reshape(6, 8), atol=0.0005)
    np.testing.assert_array_equal(g.rgb, f.rgb)
    np.testing.assert_array_equal(g.T_world_camera, f.T_world_camera)
    assert g.intrinsics() == K


def test_costmap_and_small_messages_round_trip() -> None:
    c = decode(encode(costmap()), Costmap)
    assert c.occupancy.tolist() == [[-1, 0, 100], [50, 99, 1]]
    assert c.costs.tolist() == [[255, 0, 254], [128, 253, 1]]
    assert c.origin_xy_m == (-6.0, -6.0) and c.shape == (2, 3)
    hb = Heartbeat(
        header=header(),
        service="fusion",
        state="fallback",
        pid=12,
        uptime_s=1.0,
        period_s=0.5,
        counters={"x": 3},
    )
    assert decode(encode(hb), Heartbeat) == hb
    st_ = SlowdownTrigger(
        header=header(),
        active=True,
        reason="reliability_stale",
        ratio=0.1,
        on_threshold=0.4,
        off_threshold=0.25,
    )
    assert decode(encode(st_), SlowdownTrigger) == st_


def test_reliability_quantisation_uint8_and_uint16() -> None:
    r = np.array([[0.0, 0.5, 1.0], [1.2, -0.1, np.nan]], dtype=np.float32)
    m8 = ReliabilityMap.quantise(header(), r, "drm-test", 0.3)
    assert m8.reliability.tolist() == [[0, 128, 255], [255, 0, 0]]
    back = decode(encode(m8), ReliabilityMap).to_float()
    np.testing.assert_allclose(back, [[0.0, 128 / 255, 1.0], [1.0, 0.0, 0.0]], rtol=1e-6)
    m16 = ReliabilityMap.quantise(header(), r, "drm-test", 0.3, bits=16)
    assert m16.reliability.dtype == np.uint16 and int(m16.reliability[0, 1]) == 32768


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(0.0, 1.0, allow_nan=False), min_size=1, max_size=40))
def test_reliability_quantisation_error_is_at_most_half_a_step(values: list[float]) -> None:
    r = np.array(values, dtype=np.float32).reshape(1, -1)
    back = decode(encode(ReliabilityMap.quantise(header(), r, "m", 0.3)), ReliabilityMap).to_float()
    assert float(np.max(np.abs(back - r))) <= 0.5 / 255 + 1e-6


def _raw(msg: Any) -> dict[str, Any]:
    return peek(encode(msg))


def _pack(body: dict[str, object]) -> bytes:
    return msgpack.packb(body, use_bin_type=True)  # type: ignore[no-any-return]


@pytest.mark.parametrize(
    "payload",
    [
        b"",
        b"\xc1",
        b"not msgpack at all \xff\xfe",
        msgpack.packb([1, 2, 3]),
        msgpack.packb({"type": "Costmap"}),
    ],
)
def test_garbage_is_a_schema_error(payload: bytes) -> None:
    with pytest.raises(SchemaError):
        decode(payload, Costmap)


def test_wrong_type_tag_names_the_seq() -> None:
    with pytest.raises(SchemaError, match=r"expected a Costmap message, got type 'RgbdFrame' \(seq 7\)"):
        decode(encode(frame()), Costmap)


def test_wrong_schema_version() -> None:
    body = _raw(costmap())
    body["header"]["schema_version"] = 2
    with pytest.raises(SchemaError, match="schema version 2"):
        decode(_pack(body), Costmap)


def test_oversized_payload_is_refused_before_unpacking() -> None:
    data = encode(frame())
    with pytest.raises(SchemaError, match="over the 100-byte limit"):
        decode(data, RgbdFrame, max_bytes=100)
    with pytest.raises(SchemaError, match="limit"):
        encode(frame(), max_bytes=100)


def test_array_byte_count_must_match_shape() -> None:
    body = _raw(costmap())
    body["costs"]["data"] = body["costs"]["data"][:-1]
    with pytest.raises(SchemaError, match="costs"):
        decode(_pack(body), Costmap)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("dtype", "complex64"),
        ("shape", [2, -3]),
        ("shape", []),
        ("shape", [1, 1, 1, 6]),
        ("data", "a string"),
    ],
)
def test_malformed_array_maps(field: str, value: object) -> None:
    body = _raw(costmap())
    body["occupancy"][field] = value
    with pytest.raises(SchemaError):
        decode(_pack(body), Costmap)


def test_wrong_shapes_and_dtypes_in_frames() -> None:
    body = _raw(frame())
    body["depth"]["shape"] = [8, 6]  # same byte count, transposed: does not match the camera
    with pytest.raises(SchemaError, match="depth has shape"):
        decode(_pack(body), RgbdFrame)
    body = _raw(frame())
    body["rgb"] = {"dtype": "uint8", "shape": [6, 8], "data": bytes(48)}
    with pytest.raises(SchemaError, match="rgb"):
        decode(_pack(body), RgbdFrame)
    body = _raw(costmap())
    body["costs"] = {"dtype": "uint8", "shape": [3, 2], "data": bytes(6)}
    with pytest.raises(SchemaError, match="costs has shape"):
        decode(_pack(body), Costmap)


def test_nan_anywhere_is_refused() -> None:
    depth = np.ones((6, 8), dtype=np.float32)
    depth[2, 3] = np.nan
    body = _raw(frame())
    body["depth"] = {"dtype": "float32", "shape": [6, 8], "data": depth.tobytes()}
    with pytest.raises(SchemaError, match="finite"):
        decode(_pack(body), RgbdFrame)
    pose = np.eye(4)
    pose[0, 3] = np.nan
    body = _raw(frame())
    body["T_world_camera"] = {"dtype": "float64", "shape": [4, 4], "data": pose.tobytes()}
    with pytest.raises(SchemaError, match="NaN"):
        decode(_pack(body), RgbdFrame)
    body = _raw(costmap())
    body["resolution_m"] = float("nan")
    with pytest.raises(SchemaError, match="resolution_m"):
        decode(_pack(body), Costmap)
    body = _raw(costmap())
    body["header"]["timings_ms"] = {"x": float("inf")}
    with pytest.raises(SchemaError, match="timing"):
        decode(_pack(body), Costmap)


def test_non_rigid_pose_and_out_of_range_occupancy() -> None:
    body = _raw(frame())
    body["T_world_camera"] = {"dtype": "float64", "shape": [4, 4], "data": (np.eye(4) * 2).tobytes()}
    with pytest.raises(SchemaError, match="rigid"):
        decode(_pack(body), RgbdFrame)
    body = _raw(costmap())
    body["occupancy"] = {"dtype": "int8", "shape": [2, 3], "data": np.full(6, 101, np.int8).tobytes()}
    with pytest.raises(SchemaError, match=r"-1\.\.100"):
        decode(_pack(body), Costmap)


def test_costmap_names_the_map_that_gated_it() -> None:
    c = decode(
        encode(costmap().model_copy(update={"reliability_seq": 6, "reliability_offset_ms": 33.3})), Costmap
    )
    assert (c.reliability_seq, c.reliability_offset_ms) == (6, 33.3)
    assert (costmap().reliability_seq, costmap().reliability_offset_ms) == (None, None)


@pytest.mark.parametrize(
    ("fields", "match"),
    [
        ({"reliability_seq": 6}, "both set or both null"),
        ({"reliability_offset_ms": 0.0}, "both set or both null"),
        ({"reliability_seq": 6, "reliability_offset_ms": 0.0, "gated": False}, "ungated"),
        ({"reliability_seq": -1, "reliability_offset_ms": 0.0}, "reliability_seq"),
        ({"reliability_seq": 6, "reliability_offset_ms": -1.0}, "reliability_offset_ms"),
        ({"reliability_seq": 6, "reliability_offset_ms": float("nan")}, "reliability_offset_ms"),
    ],
)
def test_bad_reliability_provenance_is_refused(fields: dict[str, object], match: str) -> None:
    body = _raw(costmap())
    body.update(fields)
    with pytest.raises(SchemaError, match=match):
        decode(_pack(body), Costmap)


def test_extra_fields_and_bad_robot_id_are_refused() -> None:
    body = _raw(costmap())
    body["surprise"] = 1
    with pytest.raises(SchemaError):
        decode(_pack(body), Costmap)
    body = _raw(costmap())
    body["header"]["robot_id"] = "a/b"
    with pytest.raises(SchemaError, match="robot_id"):
        decode(_pack(body), Costmap)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), min_size=48, max_size=48))
def test_depth_quantisation_to_uint16(values: list[float]) -> None:
    d = np.array(values, dtype=np.float32).reshape(6, 8)
    got = RgbdFrame.from_metres(header(), K, d, np.eye(4)).depth_m()
    with np.errstate(invalid="ignore", over="ignore"):
        ok = np.isfinite(d) & (d >= 0) & (d * 1000 <= 65535)
    assert np.all(got[~ok] == 0)  # NaN, inf, negative and beyond 65.535 m: no measurement
    assert np.all(np.abs(got[ok] - d[ok]) <= 0.0005 + 1e-6 * np.abs(d[ok]))
