"""Pane completion: which unreliable runs become the pane, which stay gated, kernel = numpy reference."""

from __future__ import annotations

import numpy as np
import pytest

from glareguard.errors import InputError
from glareguard.services.fusion.engine import CostmapEngine
from glareguard.services.fusion.panes import PaneScratch, complete_panes, complete_panes_numpy, pane_params

from .helpers import TINY, level_pose, small_settings

POSE = level_pose(0.0, 0.0, 0.5)  # camera 0.5 m up, looking along world +x
ROW = 6  # the optical axis' row: world z = 0.5 m at every depth, inside the obstacle band
PANE = slice(4, 11)  # columns 4..10; anchors at 3 and 11


def _params(*overrides: str):  # type: ignore[no-untyped-def]
    return pane_params(small_settings("panes.enabled=true", *overrides), TINY)


def _wall(depth_m: float = 2.0, r: float = 0.9) -> tuple[np.ndarray, np.ndarray]:
    return np.full(TINY.shape, depth_m, np.float32), np.full(TINY.shape, r, np.float32)


def _both(depth: np.ndarray, rel: np.ndarray, *overrides: str) -> tuple[np.ndarray, np.ndarray, int]:
    p = _params(*overrides)
    got = complete_panes(depth, rel, POSE, p)
    ref = complete_panes_numpy(depth, rel, POSE, p)
    reused = complete_panes(depth, rel, POSE, p, PaneScratch(depth.shape))
    for out in (got, reused):
        np.testing.assert_array_equal(out[0], ref[0])
        np.testing.assert_array_equal(out[1], ref[1])
        assert out[2] == ref[2]
    return got


def test_see_through_run_between_two_reliable_edges_becomes_the_pane() -> None:
    depth, rel = _wall()
    depth[ROW, PANE] = 5.0  # the pattern passes the glass: the wall behind reads too far
    depth[ROW, 6] = 0.0  # and a hole in it
    rel[ROW, PANE] = 0.1
    out_d, out_r, filled = _both(depth, rel)
    assert filled == 7
    np.testing.assert_allclose(out_d[ROW, PANE], 2.0, rtol=1e-6)  # the plane through the anchors
    np.testing.assert_array_equal(out_r[ROW, PANE], np.float32(0.9))  # min of the edges' R
    assert depth[ROW, 5] == 5.0 and rel[ROW, 5] == np.float32(0.1)  # inputs untouched


def test_plane_is_interpolated_in_inverse_depth() -> None:
    depth, rel = _wall()
    depth[ROW, 3], depth[ROW, 11] = 1.6, 2.4  # a slanted pane: 1/d is affine in u
    depth[ROW, PANE] = 6.0
    rel[ROW, PANE] = 0.0
    out_d, _, filled = _both(depth, rel)
    assert filled == 7
    t = (np.arange(4, 11) - 3) / 8.0
    want = 1.0 / (1.0 / 1.6 + (1.0 / 2.4 - 1.0 / 1.6) * t)
    np.testing.assert_allclose(out_d[ROW, PANE], want, rtol=1e-6)


@pytest.mark.parametrize(
    ("case", "edit"),
    [
        # reliable far depth between the edges: a doorway, not a pane (R decides, nothing else does)
        ("doorway", lambda d, r: (d.__setitem__((ROW, PANE), 5.0), r.__setitem__((ROW, PANE), 0.9))),
        # something nearer than the plane in the run: not a pane behind its frame
        ("in front", lambda d, r: (d.__setitem__((ROW, PANE), 1.0), r.__setitem__((ROW, PANE), 0.1))),
        # only holes: no support either way
        ("all holes", lambda d, r: d.__setitem__((ROW, PANE), 0.0)),
        # the right edge is 4 m further: no pane spans that (max_span_m 2)
        (
            "too wide",
            lambda d, r: (
                d.__setitem__((ROW, slice(11, None)), 6.0),
                d.__setitem__((ROW, PANE), 7.0),
                r.__setitem__((ROW, PANE), 0.1),
            ),
        ),
        # the run reaches the image border: only one edge
        (
            "border",
            lambda d, r: (d.__setitem__((ROW, slice(0, 4)), 5.0), r.__setitem__((ROW, slice(0, 4)), 0.1)),
        ),
        # two pixels: shorter than min_run_px
        (
            "short",
            lambda d, r: (d.__setitem__((ROW, slice(4, 6)), 5.0), r.__setitem__((ROW, slice(4, 6)), 0.1)),
        ),
    ],
)
def test_runs_that_are_not_panes_stay_as_measured(case: str, edit) -> None:  # type: ignore[no-untyped-def]
    depth, rel = _wall()
    edit(depth, rel)
    out_d, out_r, filled = _both(depth, rel)
    assert filled == 0, case
    np.testing.assert_array_equal(out_d, depth)
    np.testing.assert_array_equal(out_r, rel)


def test_a_hole_in_the_floor_is_not_a_pane() -> None:
    depth, rel = _wall()
    v = 11  # bottom row: yf = 0.5, so depth 1.0 is world z = 0.0, the floor
    depth[v, :] = 1.0
    depth[v, PANE] = 3.0
    rel[v, PANE] = 0.0
    _, _, filled = _both(depth, rel)
    assert filled == 0


def test_kernel_equals_numpy_reference_on_random_frames() -> None:
    rng = np.random.default_rng(7)
    p = _params("panes.min_support=0.2", "panes.max_in_front=0.3", "panes.max_span_m=4.0")
    total = 0
    scratch = PaneScratch(TINY.shape)  # one for all frames: nothing of a frame may leak into the next
    for _ in range(40):
        depth = rng.choice(np.array([0.0, 1.5, 2.0, 2.1, 4.0, 9.0], np.float32), TINY.shape)
        depth += rng.normal(0, 0.02, TINY.shape).astype(np.float32) * (depth > 0)
        rel = rng.choice(np.array([0.0, 0.2, 0.3, 0.9], np.float32), TINY.shape)
        ref = complete_panes_numpy(depth, rel, POSE, p)
        for got in (complete_panes(depth, rel, POSE, p), complete_panes(depth, rel, POSE, p, scratch)):
            np.testing.assert_array_equal(got[0], ref[0])
            np.testing.assert_array_equal(got[1], ref[1])
            assert got[2] == ref[2]
        total += ref[2]
    assert total > 0  # the random frames do exercise the fill


def test_a_frame_without_panes_comes_back_as_is_and_a_scratch_must_fit() -> None:
    depth, rel = _wall()
    out_d, out_r, filled = complete_panes(depth, rel, POSE, _params(), PaneScratch(TINY.shape))
    assert filled == 0 and out_d is depth and out_r is rel
    with pytest.raises(InputError, match="scratch"):
        complete_panes(depth, rel, POSE, _params(), PaneScratch((TINY.height + 1, TINY.width)))


@pytest.mark.parametrize(
    ("depth", "rel", "pose"),
    [
        (np.zeros((12, 16), np.float64), np.zeros((12, 16), np.float32), POSE),  # depth dtype
        (np.zeros((12, 16), np.float32), np.zeros((12, 15), np.float32), POSE),  # shapes differ
        (np.zeros((12,), np.float32), np.zeros((12,), np.float32), POSE),  # not an image
        (np.zeros((12, 16), np.float32), np.zeros((12, 16), np.float32), np.eye(3)),  # pose shape
    ],
)
def test_bad_shapes_and_dtypes_raise(depth: np.ndarray, rel: np.ndarray, pose: np.ndarray) -> None:
    for fn in (complete_panes, complete_panes_numpy):
        with pytest.raises(InputError):
            fn(depth, rel, pose, _params())


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_engine_marks_the_pane_and_keeps_the_degraded_ratio_as_measured(backend: str) -> None:
    depth, rel = _wall()
    depth[:, PANE] = 5.0
    rel[:, PANE] = 0.1
    snaps = {}
    for enabled in (False, True):
        eng = CostmapEngine(
            small_settings(f"panes.enabled={str(enabled).lower()}", "degraded.trigger=image"),
            TINY,
            "drm_rgf",
            backend=backend,
        )
        for _ in range(10):
            snap = eng.update(depth, POSE, rel)
        snaps[enabled] = (snap, eng.last_pane_pixels, eng.grid.cell_of(2.05, 0.0))
    off, on = snaps[False], snaps[True]
    assert on[2] is not None
    row, col = on[2]
    assert off[1] == 0 and on[1] > 0
    assert off[0].state[row, col] != 1  # gated see-through: the pane never enters the map
    assert on[0].state[row, col] == 1  # completed: the pane is an obstacle
    assert on[0].low_reliability_ratio == pytest.approx(off[0].low_reliability_ratio)
    assert on[0].low_reliability_ratio > 0.3
