"""Hand-computed RGF updates (Eq. 3-4) through the engine, on both backends."""

from __future__ import annotations

import numpy as np
import pytest

from glareguard.services.fusion.engine import CostmapEngine

from .helpers import TINY, level_pose, single_pixel, small_settings

BACKENDS = ["numba", "numpy"]
# Camera 1 m high at the centre of world cell (0, 0) of a 0.1 m grid, looking along +x.
POSE = level_pose(0.05, 0.05, 1.0)
# The optical-axis pixel at 2 m hits world (2.05, 0.05, 1.0): world cell ix = 20, iy = 0.
# The 60-cell window centred on the camera cell has origin (-30, -30): window (row 30, col 50).
CELL = (30, 50)
CAM = (30, 30)


def _engine(backend: str, *overrides: str) -> CostmapEngine:
    return CostmapEngine(small_settings(*overrides), TINY, backend=backend)  # type: ignore[arg-type]


@pytest.mark.parametrize("backend", BACKENDS)
def test_one_update_from_prior_with_full_reliability_gives_0575(backend: str) -> None:
    eng = _engine(backend)
    snap = eng.update(single_pixel(2.0), POSE, np.ones(TINY.shape, np.float32))
    assert snap.origin_xy_m == pytest.approx((-3.0, -3.0))
    assert snap.occupancy_prob[CELL] == np.float32(0.575)
    # The free-space ray clears the camera cell up to (not including) the endpoint cell: p = 0.85 * 0.5.
    ray = snap.occupancy_prob[30, 30:50]
    assert np.all(ray == np.float32(0.425))
    assert snap.occupancy_prob[30, 51] == np.float32(0.5)
    assert snap.state[CELL] == 0  # observed once, 0.575 < T_on: free (see hysteresis.py)
    assert np.all(snap.state[30, 30:50] == 0)
    untouched = np.ones(snap.state.shape, bool)
    untouched[30, 30:51] = False
    assert np.all(snap.state[untouched] == -1)
    assert np.all(snap.occupancy_prob[untouched] == np.float32(0.5))


@pytest.mark.parametrize("backend", BACKENDS)
def test_pixel_below_tau_leaves_map_unchanged(backend: str) -> None:
    eng = _engine(backend)
    snap = eng.update(single_pixel(2.0), POSE, np.full(TINY.shape, 0.29, np.float32))
    assert np.all(snap.occupancy_prob == np.float32(0.5))
    assert np.all(snap.state == -1)
    assert np.all(eng.last_accepted_depth_m == 0.0)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize(
    "mode,r,expected",
    [
        ("weighted_gate", 0.6, 0.85 * 0.5 + 0.15 * 0.6),
        ("gate_only", 0.6, 0.575),
        ("weighted_only", 0.2, 0.85 * 0.5 + 0.15 * 0.2),
        ("weighted_gate", 0.2, 0.5),
        ("gate_only", 0.2, 0.5),
    ],
)
def test_table_vi_modes(backend: str, mode: str, r: float, expected: float) -> None:
    eng = _engine(backend, f"rgf.mode={mode}")
    rel = np.full(TINY.shape, r, np.float32)
    snap = eng.update(single_pixel(2.0), POSE, rel)
    want = np.float32(0.85 * 0.5 + 0.15 * (float(np.float32(r)) if mode != "gate_only" else 1.0))
    if expected == 0.5:
        want = np.float32(0.5)
    assert snap.occupancy_prob[CELL] == want
    assert float(snap.occupancy_prob[CELL]) == pytest.approx(expected, abs=1e-6)


@pytest.mark.parametrize("backend", BACKENDS)
def test_pixels_in_one_cell_are_averaged_before_the_update(backend: str) -> None:
    # Pixels (8, 6) and (8, 5) at 2 m both land in the endpoint cell (z = 1.0 and 1.2).
    depth = single_pixel(2.0)
    depth[5, 8] = 2.0
    rel = np.ones(TINY.shape, np.float32)
    rel[5, 8] = 0.5
    snap = _engine(backend).update(depth, POSE, rel)
    # E = (1.0 * 1 + 0.5 * 1) / 2 = 0.75 -> p = 0.425 + 0.15 * 0.75 = 0.5375
    assert snap.occupancy_prob[CELL] == np.float32(0.85 * 0.5 + 0.15 * 0.75)


@pytest.mark.parametrize("backend", BACKENDS)
def test_repeated_hits_mark_then_clearing_unmarks(backend: str) -> None:
    eng = _engine(backend)
    rel = np.ones(TINY.shape, np.float32)
    p = 0.5
    expected_states = [0, 0, 0, 1]  # 0.575, 0.63875, 0.6929375, 0.73899 >= 0.7
    for want in expected_states:
        snap = eng.update(single_pixel(2.0), POSE, rel)
        p = 0.85 * p + 0.15
        assert float(snap.occupancy_prob[CELL]) == pytest.approx(p, abs=1e-6)
        assert snap.state[CELL] == want
    # Now the wall is gone: the pixel sees 3 m, so the old cell is on the ray -> p <- 0.85 p.
    for want in [1, 1, 0]:  # 0.628, 0.534 (>= T_off, stays occupied), 0.454 < T_off -> free
        snap = eng.update(single_pixel(3.0), POSE, rel)
        p = 0.85 * p
        assert float(snap.occupancy_prob[CELL]) == pytest.approx(p, abs=1e-6)
        assert snap.state[CELL] == want


@pytest.mark.parametrize("backend", BACKENDS)
def test_floor_hit_clears_its_cell_and_marking_wins(backend: str) -> None:
    # Camera 0.3 m high; pixel (8, 11) at 0.5 m hits the floor band z = 0.05 at x = 0.55: cell col 35.
    pose = level_pose(0.05, 0.05, 0.3)
    eng = _engine(backend)
    rel = np.ones(TINY.shape, np.float32)
    snap = eng.update(single_pixel(0.5, v=11), pose, rel)
    assert snap.occupancy_prob[30, 35] == np.float32(0.425)
    # Same cell also gets an obstacle endpoint (pixel (8, 6) at 0.5 m, z = 0.3): marking wins.
    depth = single_pixel(0.5, v=11)
    depth[6, 8] = 0.5
    eng2 = _engine(backend)
    snap2 = eng2.update(depth, pose, rel)
    assert snap2.occupancy_prob[30, 35] == np.float32(0.575)


@pytest.mark.parametrize("backend", BACKENDS)
def test_settles_at_reliability_and_never_marks_below_t_on(backend: str) -> None:
    eng = _engine(backend)
    rel = np.full(TINY.shape, 0.65, np.float32)
    for _ in range(60):
        snap = eng.update(single_pixel(2.0), POSE, rel)
    assert float(snap.occupancy_prob[CELL]) == pytest.approx(0.65, abs=1e-3)
    assert snap.state[CELL] == 0


@pytest.mark.parametrize("backend", BACKENDS)
def test_ray_beyond_clear_range_is_clipped(backend: str) -> None:
    # Endpoint at 8 m, beyond the 5 m mark and clear range: no mark; the ray is clipped at 5 m
    # (x = 0.05 + 5 = 5.05, world ix 50) and clears its last cell too. 12 m window: origin -60,
    # camera col 60, clip cell col 110.
    eng = CostmapEngine(small_settings("grid.size_m=12.0"), TINY, backend=backend)  # type: ignore[arg-type]
    snap = eng.update(single_pixel(8.0), POSE, np.ones(TINY.shape, np.float32))
    assert np.all(snap.occupancy_prob[60, 60:111] == np.float32(0.425))
    assert snap.occupancy_prob[60, 111] == np.float32(0.5)
    assert np.all(snap.state[60, 111:] == -1)


@pytest.mark.parametrize("backend", BACKENDS)
def test_ray_to_a_target_outside_the_window_still_clears_inside(backend: str) -> None:
    # 6 m window (cols 0..59, camera col 30); the clip cell (col 80) lies outside: cols 30..59 cleared.
    snap = _engine(backend).update(single_pixel(8.0), POSE, np.ones(TINY.shape, np.float32))
    assert np.all(snap.occupancy_prob[30, 30:60] == np.float32(0.425))
    assert np.all(snap.state[30, :30] == -1)
