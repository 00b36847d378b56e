"""Several cameras, one costmap: each camera of a rig has its own intrinsics and filter state, all
write the same grid, and an engine with one camera runs exactly as before."""

from __future__ import annotations

import math

import numpy as np
import pytest

from glareguard.camera import Intrinsics
from glareguard.errors import InputError
from glareguard.services.fusion.engine import METHODS, CostmapEngine

from .helpers import TINY, level_pose, small_settings

SIDE = Intrinsics(width=20, height=10, fx=12.0, fy=12.0, cx=10.0, cy=5.0, depth_scale=1000.0)


def _frames(n: int, k: Intrinsics, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [rng.uniform(0.4, 2.5, k.shape).astype(np.float32) for _ in range(n)]


@pytest.mark.parametrize("method", [m for m in METHODS if m != "baseline_tsdf"])
def test_an_added_camera_that_sends_nothing_changes_no_map_bit(method: str) -> None:
    one = CostmapEngine(small_settings(), TINY, method)
    rig = CostmapEngine(small_settings(), TINY, method)
    rig.add_camera("left", SIDE)
    rel = np.full(TINY.shape, 0.8, np.float32) if method == "drm_rgf" else None
    for i, d in enumerate(_frames(6, TINY, 1)):
        pose = level_pose(0.05 * i, 0.0, 0.3)
        a = one.update(d, pose, rel)
        b = rig.update(d, pose, rel)
        assert np.array_equal(a.costs, b.costs) and np.array_equal(a.occupancy_prob, b.occupancy_prob)
        assert (
            a.origin_xy_m == b.origin_xy_m
            and a.smoothed_low_reliability_ratio == b.smoothed_low_reliability_ratio
        )


def test_a_side_camera_marks_what_the_front_camera_cannot_see() -> None:
    s = small_settings()
    eng = CostmapEngine(s, TINY, "validity_gating")
    eng.add_camera("left", SIDE)
    assert eng.cameras == ("front", "left")
    wall = np.full(SIDE.shape, 1.2, np.float32)  # a wall 1.2 m to the robot's left
    for _ in range(4):
        eng.update(np.zeros(TINY.shape, np.float32), level_pose(0, 0, 0.3))  # front sees nothing
        snap = eng.update(wall, level_pose(0, 0, 0.3, math.pi / 2), camera_id="left")
    res = snap.resolution_m
    ix = math.floor((0.0 - snap.origin_xy_m[0]) / res)
    iy = math.floor((1.2 - snap.origin_xy_m[1]) / res)
    assert snap.costs[iy, ix] == 254  # lethal on the wall cell at (0, 1.2)
    # the front camera's rays were all empty: nothing lethal ahead of the robot
    iy0 = math.floor((0.0 - snap.origin_xy_m[1]) / res)
    assert snap.costs[iy0, ix + 12] != 254


def test_the_window_follows_the_first_camera() -> None:
    eng = CostmapEngine(small_settings(), TINY, "validity_gating")
    eng.add_camera("left", SIDE)
    d = np.zeros(TINY.shape, np.float32)
    first = eng.update(d, level_pose(1.0, 1.0, 0.3)).origin_xy_m
    # a side camera 0.45 m away (several cells) leaves the window where the first camera put it
    side = eng.update(np.zeros(SIDE.shape, np.float32), level_pose(1.0, 1.45, 0.3, 1.5), camera_id="left")
    assert side.origin_xy_m == first


def test_a_camera_before_the_first_one_recentres_on_itself() -> None:
    eng = CostmapEngine(small_settings(), TINY, "validity_gating")
    eng.add_camera("left", SIDE)
    snap = eng.update(np.zeros(SIDE.shape, np.float32), level_pose(2.0, 0.0, 0.3), camera_id="left")
    ref = CostmapEngine(small_settings(), SIDE, "validity_gating")
    assert (
        snap.origin_xy_m
        == ref.update(np.zeros(SIDE.shape, np.float32), level_pose(2.0, 0.0, 0.3)).origin_xy_m
    )


def test_rig_errors() -> None:
    eng = CostmapEngine(small_settings(), TINY, "validity_gating")
    with pytest.raises(InputError, match="not part of the rig"):
        eng.update(np.zeros(TINY.shape, np.float32), level_pose(0, 0, 0.3), camera_id="rear")
    eng.add_camera("left", SIDE)
    with pytest.raises(InputError, match="already"):
        eng.add_camera("left", SIDE)
    with pytest.raises(InputError):  # the side camera's frames have its own shape
        eng.update(np.zeros(TINY.shape, np.float32), level_pose(0, 0, 0.3), camera_id="left")
    with pytest.raises(InputError, match="one camera only"):
        CostmapEngine(small_settings(), TINY, "baseline_tsdf").add_camera("left", SIDE)


def test_reset_clears_every_camera() -> None:
    eng = CostmapEngine(small_settings(), TINY, "temporal_rejection")
    eng.add_camera("left", SIDE)
    for _ in range(3):
        eng.update(np.full(TINY.shape, 1.5, np.float32), level_pose(0, 0, 0.3))
        eng.update(np.full(SIDE.shape, 1.5, np.float32), level_pose(0, 0, 0.3, 1.5), camera_id="left")
    eng.reset()
    fresh = CostmapEngine(small_settings(), TINY, "temporal_rejection")
    fresh.add_camera("left", SIDE)
    a = eng.update(np.full(SIDE.shape, 1.1, np.float32), level_pose(0, 0, 0.3, 1.5), camera_id="left")
    b = fresh.update(np.full(SIDE.shape, 1.1, np.float32), level_pose(0, 0, 0.3, 1.5), camera_id="left")
    assert np.array_equal(a.costs, b.costs)


def test_a_rig_with_pane_completion_keeps_each_cameras_buffers_apart() -> None:
    # frames of two shapes, alternating: each camera's pane buffers must fit its own frames
    s = small_settings("panes.enabled=true", "panes.min_support=0.2", "panes.max_span_m=4.0")
    rigs = {b: CostmapEngine(s, TINY, "drm_rgf", backend=b) for b in ("numba", "numpy")}
    for eng in rigs.values():
        eng.add_camera("left", SIDE)
    rng = np.random.default_rng(4)
    filled = 0
    for i in range(8):
        for cam, k, yaw in (("front", TINY, 0.0), ("left", SIDE, math.pi / 2)):
            depth = rng.choice(np.array([0.0, 1.5, 2.0, 4.0], np.float32), k.shape)
            rel = rng.choice(np.array([0.1, 0.9], np.float32), k.shape)
            pose = level_pose(0.05 * i, 0.0, 0.5, yaw)
            snaps = {b: e.update(depth, pose, rel, camera_id=cam) for b, e in rigs.items()}
            np.testing.assert_array_equal(snaps["numba"].occupancy_prob, snaps["numpy"].occupancy_prob)
            np.testing.assert_array_equal(snaps["numba"].state, snaps["numpy"].state)
            filled += rigs["numba"].last_pane_pixels
            assert rigs["numba"].last_pane_pixels == rigs["numpy"].last_pane_pixels
    assert filled > 0  # the frames do hold panes
