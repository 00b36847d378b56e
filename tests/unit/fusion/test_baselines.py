from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from glareguard.services.fusion.baselines.median import median_filter_depth
from glareguard.services.fusion.baselines.temporal import TemporalFilter
from glareguard.services.fusion.engine import CostmapEngine

from .helpers import TINY, level_pose, single_pixel, small_settings

POSE = level_pose(0.05, 0.05, 1.0)


def test_median_removes_spike_and_fills_isolated_hole() -> None:
    d = np.ones((7, 7), np.float32)
    d[3, 3] = 5.0  # spike
    d[1, 5] = 0.0  # hole
    out = median_filter_depth(d)
    assert out[3, 3] == 1.0
    assert out[1, 5] == 1.0
    assert np.all(out == 1.0)


def test_median_keeps_large_holes_and_averages_even_counts() -> None:
    d = np.zeros((5, 5), np.float32)
    d[0, :3] = [1.0, 2.0, 4.0]  # 3 valid of 25: hole at the centre
    assert median_filter_depth(d)[2, 2] == 0.0
    # Corner window (0, 0) is 3 x 3 = 9 pixels; with 4 valid values of 9 < 50%: hole.
    e = np.zeros((5, 5), np.float32)
    e[0, 0], e[0, 1], e[1, 0], e[1, 1] = 1.0, 2.0, 3.0, 4.0
    assert median_filter_depth(e)[0, 0] == 0.0
    e[0, 2], e[2, 2] = 6.0, 10.0  # now 6 valid of 9 -> median of [1,2,3,4,6,10] = (3 + 4) / 2
    assert median_filter_depth(e)[0, 0] == 3.5


def test_median_rejects_even_kernel() -> None:
    with pytest.raises(ValueError):
        median_filter_depth(np.ones((3, 3), np.float32), kernel=4)


def test_temporal_filter_librealsense_sequence() -> None:
    f = TemporalFilter((1, 1), alpha=0.4, delta_m=0.02, persistence_valid=2, persistence_window=4)
    seq = [1.0, 1.01, 0.0, 0.0, 0.0, 0.0]
    out = [float(f.apply(np.array([[v]], np.float32))[0, 0]) for v in seq]
    smooth = float(np.float32(0.4 * np.float64(np.float32(1.01)) + 0.6 * 1.0))
    # valid, smoothed (|1.01 - 1.0| < 20 mm), then holes filled while 2 of the previous 4 frames were valid.
    assert out == pytest.approx([1.0, smooth, smooth, smooth, smooth, 0.0])
    g = TemporalFilter((1, 1))
    jump = [float(g.apply(np.array([[v]], np.float32))[0, 0]) for v in [1.0, 2.0, 0.0]]
    # A jump >= delta is an edge: not smoothed, and it restarts the history (1 valid frame: no fill).
    assert jump == [1.0, 2.0, 0.0]
    g.reset()
    assert g.last[0, 0] == 0.0 and g.history[0, 0] == 0


def test_gating_baseline_ignores_reliability() -> None:
    eng = CostmapEngine(small_settings(), TINY, method="validity_gating")
    zero_rel = np.zeros(TINY.shape, np.float32)
    for _ in range(4):
        snap = eng.update(single_pixel(2.0), POSE, zero_rel)
    assert snap.occupancy_prob[30, 50] == pytest.approx(0.5 * 0.85**4 + (1 - 0.85**4), abs=1e-6)
    assert snap.state[30, 50] == 1
    assert snap.low_reliability_ratio == 0.0


def test_spatial_median_baseline_drops_isolated_spike() -> None:
    depth = np.full(TINY.shape, 4.0, np.float32)
    depth[6, 8] = 2.0  # one spike pixel in front of a wall at 4 m
    eng = CostmapEngine(small_settings(), TINY, method="spatial_median")
    eng.update(depth, POSE)
    assert eng.last_accepted_depth_m[6, 8] == 4.0
    raw = CostmapEngine(small_settings(), TINY, method="validity_gating")
    raw.update(depth, POSE)
    assert raw.last_accepted_depth_m[6, 8] == 2.0


def test_temporal_baseline_fills_short_holes() -> None:
    eng = CostmapEngine(small_settings(), TINY, method="temporal_rejection")
    for _ in range(2):
        eng.update(single_pixel(2.0), POSE)
    eng.update(np.zeros(TINY.shape, np.float32), POSE)
    assert eng.last_accepted_depth_m[6, 8] == 2.0


def test_tsdf_baseline_slices_the_wall() -> None:
    # Plane x = 2.05 facing the camera: every pixel measures depth 2.0.
    eng = CostmapEngine(small_settings(), TINY, method="baseline_tsdf")
    snap = eng.update(np.full(TINY.shape, 2.0, np.float32), POSE)
    row = snap.state[30]
    assert row[50] == 1  # column centre x = 2.05: sdf = 0 -> surface
    assert np.all(row[31:50] == 0)  # observed in front of the surface: free
    assert row[51] == 0  # behind but within truncation: observed, |sdf| = 0.1 >= voxel: free
    assert row[52] == -1  # sdf = -0.2 < -truncation: never integrated
    assert snap.costs[30, 50] == 254
    # A second frame keeps it (weighted average of equal observations).
    snap2 = eng.update(np.full(TINY.shape, 2.0, np.float32), POSE)
    np.testing.assert_array_equal(snap2.state, snap.state)


def test_tsdf_content_survives_window_shift() -> None:
    eng = CostmapEngine(small_settings(), TINY, method="baseline_tsdf")
    eng.update(np.full(TINY.shape, 2.0, np.float32), POSE)
    snap = eng.update(np.zeros(TINY.shape, np.float32), level_pose(0.55, 0.05, 1.0))
    assert snap.state[30, 45] == 1  # world x 2.05 is 5 cells further left


def _median_reference(d: np.ndarray, k: int = 5, frac: float = 0.5) -> np.ndarray:
    """Slow, obvious version of the hole-aware median (np.sort per window)."""
    h, w = d.shape
    r = k // 2
    out = np.zeros_like(d)
    for v in range(h):
        for u in range(w):
            win = d[max(v - r, 0) : v + r + 1, max(u - r, 0) : u + r + 1]
            vals = np.sort(win[win > 0])
            n = vals.size
            if n >= max(1, math.ceil(frac * win.size - 1e-9)):
                if n % 2:
                    out[v, u] = vals[n // 2]
                else:
                    out[v, u] = np.float32(0.5 * (float(vals[n // 2 - 1]) + float(vals[n // 2])))
    return out


@settings(max_examples=30, deadline=None)
@given(hnp.arrays(np.float32, (9, 11), elements=st.sampled_from([0.0, 0.0, 0.5, 1.0, 1.5, 2.25, 3.0, 7.0])))
def test_median_matches_sorting_reference(d: np.ndarray) -> None:
    np.testing.assert_array_equal(median_filter_depth(d), _median_reference(d))
