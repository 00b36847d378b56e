"""``band.mirror_below_m``: an endpoint below the floor is a glossy floor's mirror image; with the
setting it becomes a floor hit where its ray met the floor, and clears nothing beyond that point."""

from __future__ import annotations

import numpy as np
import pytest

from glareguard.errors import ConfigError
from glareguard.services.fusion.engine import CostmapEngine

from .helpers import (
    TINY,
    floor_ahead_pose,
    kernels_agree_and_differ_from,
    p_on_axis,
    single_pixel,
    small_settings,
)
from .test_kernels import _frames


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_a_mirror_point_is_a_floor_hit_where_its_ray_met_the_floor(backend: str) -> None:
    depth = single_pixel(3.0)  # along the central ray: x = 3 cos(pitch) = 2.91 m, z = -0.23 m
    ones = np.ones(TINY.shape, np.float32)
    paper = CostmapEngine(small_settings(), TINY, backend=backend)
    clip = CostmapEngine(small_settings("band.mirror_below_m=0.05"), TINY, backend=backend)
    sp = paper.update(depth, floor_ahead_pose(), ones)
    sc = clip.update(depth, floor_ahead_pose(), ones)
    # the paper's rule: a floor hit 2.91 m out, and the ray clears everything before it
    assert p_on_axis(paper, 2.91, sp.occupancy_prob) == pytest.approx(0.425)
    assert p_on_axis(paper, 2.5, sp.occupancy_prob) == pytest.approx(0.425)
    # clipped: the floor hit is where the ray met the floor (2.0 m); nothing beyond it is touched
    assert p_on_axis(clip, 2.01, sc.occupancy_prob) == pytest.approx(0.425)
    assert p_on_axis(clip, 1.5, sc.occupancy_prob) == pytest.approx(0.425)
    for x in (2.2, 2.5, 2.91):
        assert p_on_axis(clip, x, sc.occupancy_prob) == 0.5


def test_points_above_the_clip_depth_are_unchanged() -> None:
    depth = single_pixel(2.02)  # 1 cm below the floor: floor noise, not a mirror image
    ones = np.ones(TINY.shape, np.float32)
    a = CostmapEngine(small_settings(), TINY).update(depth, floor_ahead_pose(), ones)
    b = CostmapEngine(small_settings("band.mirror_below_m=0.05"), TINY).update(
        depth, floor_ahead_pose(), ones
    )
    np.testing.assert_array_equal(a.occupancy_prob, b.occupancy_prob)


@pytest.mark.parametrize("method", ["drm_rgf", "validity_gating", "spatial_median"])
def test_numba_and_numpy_identical_with_mirror_clip(method: str) -> None:
    cfg = small_settings("band.mirror_below_m=0.05", "ranges.mark_range_m=4.0", "ranges.clear_range_m=4.5")
    plain = small_settings("ranges.mark_range_m=4.0", "ranges.clear_range_m=4.5")
    # these frames do hold mirror points: the comparison is not of two paper rules
    assert kernels_agree_and_differ_from(cfg, plain, method, _frames(11, 12))


@pytest.mark.parametrize("bad", ["0", "-0.1"])
def test_the_setting_must_be_positive(bad: str) -> None:
    with pytest.raises(ConfigError):
        small_settings(f"band.mirror_below_m={bad}")
