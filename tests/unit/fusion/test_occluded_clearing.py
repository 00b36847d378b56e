"""``ranges.clear_through_occupied`` false: a free-space ray ends before the first cell the map holds
occupied, so far depth seen through (or mirrored in) a mapped pane neither clears the pane nor what lies
behind it; drm_rgf only, the baselines keep the standard raytrace."""

from __future__ import annotations

import math

import numpy as np
import pytest

from glareguard.services.fusion.engine import CostmapEngine

from .helpers import TINY, level_pose, small_settings
from .test_kernels import _frames

POSE = level_pose(0.0, 0.0, 0.5)  # 0.5 m up, looking along world +x: the centre row stays in the band
BAND_ROWS = slice(4, 9)  # rows whose points at 1.5-2.8 m stay inside the 0.1-2.0 m band


def _cell_p(engine: CostmapEngine, x_m: float, p: np.ndarray) -> float:
    ox, oy = engine.grid.origin_xy_m
    res = engine.grid.resolution_m
    return float(p[math.floor((0.0 - oy) / res), math.floor((x_m - ox) / res)])


def _wall_then_see_through(engine: CostmapEngine, n_see: int) -> tuple[float, float]:
    """A pane at 1.5 m seen for 12 frames, then ``n_see`` frames that read through it to 2.8 m;
    (p of the pane's cell, p of a cell between pane and far wall)."""
    rel = np.ones(TINY.shape, np.float32)
    wall = np.zeros(TINY.shape, np.float32)
    wall[BAND_ROWS, 6:11] = 1.5
    far = np.zeros(TINY.shape, np.float32)
    far[BAND_ROWS, 6:11] = 2.8
    for _ in range(12):
        snap = engine.update(wall, POSE, rel)
    assert _cell_p(engine, 1.5, snap.occupancy_prob) > 0.7  # the pane is in the map
    for _ in range(n_see):
        snap = engine.update(far, POSE, rel)
    return _cell_p(engine, 1.5, snap.occupancy_prob), _cell_p(engine, 2.2, snap.occupancy_prob)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_see_through_depth_clears_a_mapped_pane_only_with_the_standard_raytrace(backend: str) -> None:
    standard = CostmapEngine(small_settings(), TINY, backend=backend)
    occluding = CostmapEngine(small_settings("ranges.clear_through_occupied=false"), TINY, backend=backend)
    p_pane, p_behind = _wall_then_see_through(standard, 10)
    assert p_pane < 0.5 and p_behind < 0.5  # the paper's raytrace wipes the pane
    p_pane, p_behind = _wall_then_see_through(occluding, 10)
    assert p_pane > 0.7  # the pane holds
    assert p_behind == 0.5  # and the cell behind it was never cleared


@pytest.mark.parametrize("method", ["drm_rgf", "validity_gating", "spatial_median"])
def test_numba_and_numpy_identical_and_baselines_ignore_the_setting(method: str) -> None:
    cfg = small_settings("ranges.clear_through_occupied=false", "ranges.clear_range_m=4.5")
    plain_cfg = small_settings("ranges.clear_range_m=4.5")
    a = CostmapEngine(cfg, TINY, method=method, backend="numba")
    b = CostmapEngine(cfg, TINY, method=method, backend="numpy")
    plain = CostmapEngine(plain_cfg, TINY, method=method)
    differs = False
    # the same frames over and over: cells become occupied, and later rays meet them
    frames = _frames(5, 2) * 12
    for depth, rel, pose in frames:
        sa, sb, sp = a.update(depth, pose, rel), b.update(depth, pose, rel), plain.update(depth, pose, rel)
        np.testing.assert_array_equal(sa.occupancy_prob, sb.occupancy_prob)
        np.testing.assert_array_equal(sa.state, sb.state)
        differs |= not np.array_equal(sa.occupancy_prob, sp.occupancy_prob)
    assert differs == (method == "drm_rgf")
