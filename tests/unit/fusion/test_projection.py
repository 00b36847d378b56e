from __future__ import annotations

import numpy as np
import pytest

from glareguard.services.fusion.projection import backproject, classify_endpoints, valid_mask
from glareguard.services.fusion.settings import FusionSettings

from .helpers import TINY, level_pose


def test_known_pixel_lands_at_known_world_point() -> None:
    # Pixel (u=10, v=3), depth 2 m: x_c = (10-8)/10*2 = 0.4, y_c = (3-6)/10*2 = -0.6, z_c = 2.
    # Camera at (1, 2, 0.5) looking along +x: world = (1 + 2, 2 - 0.4, 0.5 + 0.6).
    depth = np.zeros(TINY.shape, np.float32)
    depth[3, 10] = 2.0
    pose = level_pose(1.0, 2.0, 0.5)
    proj = backproject(depth, TINY, pose, depth > 0)
    assert proj.flat_index.tolist() == [3 * 16 + 10]
    np.testing.assert_allclose(proj.camera[0], [0.4, -0.6, 2.0], atol=1e-12)
    np.testing.assert_allclose(proj.world[0], [3.0, 1.6, 1.1], atol=1e-12)
    np.testing.assert_allclose(proj.range_m[0], np.sqrt(0.16 + 0.36 + 4.0), atol=1e-12)


def test_valid_mask_applies_sensor_range() -> None:
    s = FusionSettings().sensor
    depth = np.array([[0.0, 0.1, 0.17, 5.0, 10.0, 10.5]], np.float32)
    assert valid_mask(depth, s).tolist() == [[False, False, True, True, True, False]]


def test_classify_endpoints_by_height_and_range() -> None:
    s = FusionSettings()
    depth = np.zeros(TINY.shape, np.float32)
    pose = level_pose(0.0, 0.0, 0.3)
    depth[6, 8] = 3.0  # z = 0.3, in band, within 5 m -> obstacle
    depth[11, 8] = 0.5  # z = 0.3 - 0.25 = 0.05 -> floor hit within clear range
    depth[6, 0] = 9.0  # in band but beyond the 5 m mark range -> neither
    depth[0, 8] = 4.0  # z = 0.3 + 2.4 = 2.7 -> above the band
    proj = backproject(depth, TINY, pose, depth > 0)
    cls = classify_endpoints(proj, s.band, s.ranges)
    by_pixel = {int(i): k for k, i in enumerate(proj.flat_index)}
    obstacle = {p for p, k in by_pixel.items() if cls.obstacle[k]}
    floor = {p for p, k in by_pixel.items() if cls.floor[k]}
    assert obstacle == {6 * 16 + 8}
    assert floor == {11 * 16 + 8}
    assert not cls.below_top[by_pixel[8]]


@pytest.mark.parametrize("v,expected_z", [(6, 0.3), (11, 0.05)])
def test_height_of_pixel_rows(v: int, expected_z: float) -> None:
    depth = np.zeros(TINY.shape, np.float32)
    depth[v, 8] = 0.5
    proj = backproject(depth, TINY, level_pose(0.0, 0.0, 0.3), depth > 0)
    assert proj.world[0, 2] == pytest.approx(expected_z)
