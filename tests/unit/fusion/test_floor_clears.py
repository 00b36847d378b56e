"""``band.floor_clears`` false (an experiment, Nav2's obstacle layer): endpoints below the band are
dropped before marking and clearing, so a floor hit clears nothing and only rays to endpoints in the
band clear; both kernels agree."""

from __future__ import annotations

import math

import numpy as np
import pytest

from glareguard.services.fusion.engine import CostmapEngine

from .helpers import TINY, level_pose, single_pixel, small_settings
from .test_kernels import _frames

PITCH = -math.atan2(0.5, 2.0)  # the central ray from 0.5 m high meets the floor 2 m ahead


def _down_pose() -> np.ndarray:
    t = level_pose(0.0, 0.0, 0.5)
    c, s = math.cos(PITCH), math.sin(PITCH)
    t[:3, :3] = t[:3, :3] @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]], float)
    return t


def _p_at(engine: CostmapEngine, x_m: float, p: np.ndarray) -> float:
    ox, oy = engine.grid.origin_xy_m
    res = engine.grid.resolution_m
    return float(p[math.floor((0.0 - oy) / res), math.floor((x_m - ox) / res)])


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_a_floor_hit_clears_only_under_the_design_rule(backend: str) -> None:
    floor = single_pixel(math.hypot(0.5, 2.0))  # the central ray's floor point, 2 m ahead
    ones = np.ones(TINY.shape, np.float32)
    design = CostmapEngine(small_settings(), TINY, backend=backend)
    nav2 = CostmapEngine(small_settings("band.floor_clears=false"), TINY, backend=backend)
    sd = design.update(floor, _down_pose(), ones)
    sn = nav2.update(floor, _down_pose(), ones)
    for x in (1.0, 1.95):  # along the ray, and the floor hit's own cell (it lands just short of x = 2)
        assert _p_at(design, x, sd.occupancy_prob) == pytest.approx(0.425)
        assert _p_at(nav2, x, sn.occupancy_prob) == 0.5


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_a_ray_to_an_obstacle_still_clears(backend: str) -> None:
    wall = single_pixel(2.0)  # level camera 0.5 m up: a point 2 m ahead at z = 0.5, in the band
    nav2 = CostmapEngine(small_settings("band.floor_clears=false"), TINY, backend=backend)
    snap = nav2.update(wall, level_pose(0.0, 0.0, 0.5), np.ones(TINY.shape, np.float32))
    assert _p_at(nav2, 1.0, snap.occupancy_prob) == pytest.approx(0.425)
    assert _p_at(nav2, 2.0, snap.occupancy_prob) == pytest.approx(0.575)


@pytest.mark.parametrize("method", ["drm_rgf", "validity_gating"])
def test_numba_and_numpy_identical_without_floor_clearing(method: str) -> None:
    cfg = small_settings("band.floor_clears=false", "ranges.clear_range_m=4.5")
    a = CostmapEngine(cfg, TINY, method=method, backend="numba")
    b = CostmapEngine(cfg, TINY, method=method, backend="numpy")
    plain = CostmapEngine(small_settings("ranges.clear_range_m=4.5"), TINY, method=method)
    differs = False
    for depth, rel, pose in _frames(13, 12):
        sa, sb, sp = a.update(depth, pose, rel), b.update(depth, pose, rel), plain.update(depth, pose, rel)
        np.testing.assert_array_equal(sa.occupancy_prob, sb.occupancy_prob)
        np.testing.assert_array_equal(sa.state, sb.state)
        differs |= not np.array_equal(sa.occupancy_prob, sp.occupancy_prob)
    assert differs  # the frames do hold floor hits
