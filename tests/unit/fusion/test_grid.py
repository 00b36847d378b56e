from __future__ import annotations

import numpy as np
import pytest

from glareguard.services.fusion.engine import CostmapEngine
from glareguard.services.fusion.grid import RollingGrid

from .helpers import TINY, level_pose, single_pixel, small_settings


def test_window_is_centred_and_world_anchored() -> None:
    g = RollingGrid(10, 0.5)
    assert g.origin_xy_m == (-2.5, -2.5)
    assert g.cell_of(0.1, 0.1) == (5, 5)
    assert g.cell_of(-2.6, 0.0) is None
    assert g.recenter(0.2, 0.3) is False  # same centre cell
    assert g.recenter(1.1, -0.6) is True  # world cell (2, -2)
    assert g.origin_xy_m == (-1.5, -3.5)
    assert g.cell_of(1.1, -0.6) == (5, 5)


def test_shift_keeps_content_at_world_position_and_resets_exposed_cells() -> None:
    g = RollingGrid(10, 1.0)
    layer = g.add_layer("v", np.float32, 0.5)
    col = g.add_layer("c", np.float32, 0.0, depth=3)
    r, c = g.cell_of(2.5, -1.5)  # type: ignore[misc]
    layer[r, c] = 0.9
    col[r, c, :] = [1.0, 2.0, 3.0]
    g.recenter(3.5, 1.5)  # origin moves by (+3, +1) cells
    r2, c2 = g.cell_of(2.5, -1.5)  # type: ignore[misc]
    assert (r2, c2) == (r - 1, c - 3)
    assert layer[r2, c2] == np.float32(0.9)
    assert col[r2, c2].tolist() == [1.0, 2.0, 3.0]
    assert np.all(layer[:, -3:] == 0.5)  # newly exposed columns are prior
    assert np.all(layer[-1:, :] == 0.5)
    assert np.count_nonzero(layer != 0.5) == 1
    g.recenter(500.0, 0.0)  # jump further than the window: everything resets
    assert np.all(layer == 0.5)
    assert np.all(col == 0.0)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_engine_window_shift_keeps_obstacle_world_position(backend: str) -> None:
    eng = CostmapEngine(small_settings(), TINY, backend=backend)  # type: ignore[arg-type]
    pose = level_pose(0.05, 0.05, 1.0)
    rel = np.ones(TINY.shape, np.float32)
    for _ in range(4):
        snap = eng.update(single_pixel(2.0), pose, rel)
    assert snap.state[30, 50] == 1  # obstacle at world cell (20, 0): x in [2.0, 2.1)
    # The robot drives 1.0 m forward; the wall cell must move 10 columns left in the window.
    moved = eng.update(np.zeros(TINY.shape, np.float32), level_pose(1.05, 0.05, 1.0), rel)
    assert moved.origin_xy_m == pytest.approx((-2.0, -3.0))
    assert moved.state[30, 40] == 1
    assert moved.occupancy_prob[30, 40] == snap.occupancy_prob[30, 50]
    ox, _ = moved.origin_xy_m
    assert ox + 40 * moved.resolution_m == pytest.approx(2.0)
    assert np.all(moved.state[:, 50:] == -1)  # newly exposed columns are unknown
    assert np.all(moved.occupancy_prob[:, 50:] == np.float32(0.5))


def test_robot_xy_centres_the_window() -> None:
    eng = CostmapEngine(small_settings(), TINY, method="validity_gating")
    snap = eng.update(np.zeros(TINY.shape, np.float32), level_pose(0.05, 0.05, 1.0), robot_xy_m=(1.05, 2.05))
    assert snap.origin_xy_m == pytest.approx((1.0 - 3.0, 2.0 - 3.0))
