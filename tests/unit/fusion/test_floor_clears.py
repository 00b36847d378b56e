"""``band.floor_clears`` false (an experiment, Nav2's obstacle layer): endpoints below the band are
dropped before marking and clearing, so a floor hit clears nothing and only rays to endpoints in the
band clear; both kernels agree."""

from __future__ import annotations

import math

import numpy as np
import pytest

from glareguard.services.fusion.engine import CostmapEngine

from .helpers import (
    TINY,
    floor_ahead_pose,
    kernels_agree_and_differ_from,
    level_pose,
    p_on_axis,
    single_pixel,
    small_settings,
)
from .test_kernels import _frames


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_a_floor_hit_clears_only_under_the_design_rule(backend: str) -> None:
    floor = single_pixel(math.hypot(0.5, 2.0))  # the central ray's floor point, 2 m ahead
    ones = np.ones(TINY.shape, np.float32)
    design = CostmapEngine(small_settings(), TINY, backend=backend)
    nav2 = CostmapEngine(small_settings("band.floor_clears=false"), TINY, backend=backend)
    sd = design.update(floor, floor_ahead_pose(), ones)
    sn = nav2.update(floor, floor_ahead_pose(), ones)
    for x in (1.0, 1.95):  # along the ray, and the floor hit's own cell (it lands just short of x = 2)
        assert p_on_axis(design, x, sd.occupancy_prob) == pytest.approx(0.425)
        assert p_on_axis(nav2, x, sn.occupancy_prob) == 0.5


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_a_ray_to_an_obstacle_still_clears(backend: str) -> None:
    wall = single_pixel(2.0)  # level camera 0.5 m up: a point 2 m ahead at z = 0.5, in the band
    nav2 = CostmapEngine(small_settings("band.floor_clears=false"), TINY, backend=backend)
    snap = nav2.update(wall, level_pose(0.0, 0.0, 0.5), np.ones(TINY.shape, np.float32))
    assert p_on_axis(nav2, 1.0, snap.occupancy_prob) == pytest.approx(0.425)
    assert p_on_axis(nav2, 2.0, snap.occupancy_prob) == pytest.approx(0.575)


@pytest.mark.parametrize("method", ["drm_rgf", "validity_gating"])
def test_numba_and_numpy_identical_without_floor_clearing(method: str) -> None:
    cfg = small_settings("band.floor_clears=false", "ranges.clear_range_m=4.5")
    plain = small_settings("ranges.clear_range_m=4.5")
    assert kernels_agree_and_differ_from(cfg, plain, method, _frames(13, 12))  # the frames hold floor hits
