"""The numba kernel and the plain-numpy reference give identical maps; no input yields NaN or bad codes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from glareguard.services.fusion.engine import METHODS, CostmapEngine

from .helpers import TINY, level_pose, small_settings

VALID_CODES = set(range(0, 253)) | {253, 254, 255}


def _pitched(x: float, y: float, z: float, yaw: float, pitch: float) -> np.ndarray:
    t = level_pose(x, y, z, yaw)
    c, s = math.cos(pitch), math.sin(pitch)
    rx = np.array([[1, 0, 0], [0, c, -s], [0, s, c]], float)  # about the optical x axis
    t[:3, :3] = t[:3, :3] @ rx
    return t


def _frames(seed: int, n: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        depth = rng.uniform(0.0, 12.0, TINY.shape).astype(np.float32)
        depth[rng.random(TINY.shape) < 0.2] = 0.0
        rel = rng.random(TINY.shape).astype(np.float32)
        rel[rng.random(TINY.shape) < 0.1] = 0.3  # exactly at the gate
        pose = _pitched(
            0.3 * i + 0.01, -0.17 * i, rng.uniform(0.2, 1.5), rng.uniform(-3, 3), rng.uniform(-0.5, 0.2)
        )
        out.append((depth, rel, pose))
    return out


COMBOS = [("drm_rgf", m) for m in ("weighted_gate", "weighted_only", "gate_only")] + [
    (m, "weighted_gate") for m in ("validity_gating", "spatial_median", "temporal_rejection")
]


@pytest.mark.parametrize("method,mode", COMBOS)
def test_numba_and_numpy_give_identical_maps(method: str, mode: str) -> None:
    cfg = small_settings(f"rgf.mode={mode}", "ranges.mark_range_m=4.0", "ranges.clear_range_m=4.5")
    a = CostmapEngine(cfg, TINY, method=method, backend="numba")
    b = CostmapEngine(cfg, TINY, method=method, backend="numpy")
    for depth, rel, pose in _frames(7, 12):
        sa = a.update(depth, pose, rel)
        sb = b.update(depth, pose, rel)
        np.testing.assert_array_equal(sa.occupancy_prob, sb.occupancy_prob)
        np.testing.assert_array_equal(sa.state, sb.state)
        np.testing.assert_array_equal(sa.costs, sb.costs)
        np.testing.assert_array_equal(a.last_accepted_depth_m, b.last_accepted_depth_m)
        assert sa.low_reliability_ratio == sb.low_reliability_ratio
    assert np.count_nonzero(sa.state >= 0) > 50  # the maps compared are not trivially empty


def test_identical_on_full_resolution_frame() -> None:
    from glareguard.camera import D435_848x480

    cfg = small_settings("grid.size_m=12.0", "grid.resolution_m=0.05")
    rng = np.random.default_rng(3)
    depth = rng.uniform(0.1, 9.0, D435_848x480.shape).astype(np.float32)
    rel = rng.random(D435_848x480.shape).astype(np.float32)
    pose = _pitched(0.4, 0.2, 0.3, 0.7, -0.17)
    a = CostmapEngine(cfg, D435_848x480, backend="numba").update(depth, pose, rel)
    b = CostmapEngine(cfg, D435_848x480, backend="numpy").update(depth, pose, rel)
    np.testing.assert_array_equal(a.occupancy_prob, b.occupancy_prob)
    np.testing.assert_array_equal(a.state, b.state)
    np.testing.assert_array_equal(a.costs, b.costs)


depth_values = st.one_of(st.just(0.0), st.floats(0.0, 15.0, width=32))


@settings(max_examples=40, deadline=None)
@given(
    depth=hnp.arrays(np.float32, TINY.shape, elements=depth_values),
    rel=hnp.arrays(np.float32, TINY.shape, elements=st.floats(0.0, 1.0, width=32)),
    x=st.floats(-4.0, 4.0),
    y=st.floats(-4.0, 4.0),
    z=st.floats(0.05, 2.5),
    yaw=st.floats(-math.pi, math.pi),
    pitch=st.floats(-1.2, 1.2),
    method=st.sampled_from(METHODS),
)
def test_no_input_produces_nan_or_out_of_range_cells(
    depth: np.ndarray, rel: np.ndarray, x: float, y: float, z: float, yaw: float, pitch: float, method: str
) -> None:
    eng = CostmapEngine(small_settings("grid.size_m=3.0"), TINY, method=method)
    pose = _pitched(x, y, z, yaw, pitch)
    for _ in range(2):
        snap = eng.update(depth, pose, rel)
    p = snap.occupancy_prob
    assert p.dtype == np.float32 and np.all(np.isfinite(p))
    assert np.all((p >= 0.0) & (p <= 1.0))
    assert set(np.unique(snap.state).tolist()) <= {-1, 0, 1}
    assert set(np.unique(snap.costs).tolist()) <= VALID_CODES
    assert np.all(snap.costs[snap.state == 1] == 254)
    assert 0.0 <= snap.low_reliability_ratio <= 1.0
    acc = eng.last_accepted_depth_m
    assert np.all((acc == 0.0) | (acc == depth) | (method in ("spatial_median", "temporal_rejection")))
