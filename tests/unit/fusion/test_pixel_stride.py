"""``rgf.pixel_stride``: fusing every s-th pixel is exactly fusing the strided image with scaled intrinsics."""

from __future__ import annotations

import numpy as np
import pytest

from glareguard.camera import Intrinsics
from glareguard.services.fusion.engine import CostmapEngine

from .helpers import TINY, level_pose, small_settings

FRAMES = 15


def _frames(seed: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """A wall 2 m ahead above the horizon, the floor below it (camera 0.5 m up), holes, 15 % gated."""
    rng = np.random.default_rng(seed)
    v = np.arange(TINY.height, dtype=np.float64)[:, None]
    yf = (v - TINY.cy) / TINY.fy
    floor = np.where(yf > 0, 0.5 / np.maximum(yf, 1e-9), np.inf)
    base = np.minimum(np.full(TINY.shape, 2.0), floor).astype(np.float32)
    out = []
    for _ in range(FRAMES):
        depth = base + rng.normal(0, 0.01, TINY.shape).astype(np.float32)
        depth[rng.random(TINY.shape) < 0.1] = 0.0
        rel = rng.uniform(0.8, 1.0, TINY.shape).astype(np.float32)
        rel[rng.random(TINY.shape) < 0.15] = 0.1  # gated
        out.append((depth, rel, level_pose(0.0, 0.0, 0.5)))  # static: the wall stays in its cells
    return out


def _run(engine: CostmapEngine, frames: list, sub: tuple[slice, slice] | None = None):  # type: ignore[no-untyped-def]
    snap = None
    for depth, rel, pose in frames:
        d, r = (
            (depth, rel)
            if sub is None
            else (np.ascontiguousarray(depth[sub]), np.ascontiguousarray(rel[sub]))
        )
        snap = engine.update(d, pose, r)
    assert snap is not None
    return snap


@pytest.mark.parametrize("stride", [2, 3])
@pytest.mark.parametrize("method", ["drm_rgf", "validity_gating"])
def test_stride_equals_the_strided_image_with_scaled_intrinsics(stride: int, method: str) -> None:
    frames = _frames(stride)
    ov = ("degraded.trigger=image", "degraded.denominator=all")
    strided = CostmapEngine(small_settings(f"rgf.pixel_stride={stride}", *ov), TINY, method)
    got = _run(strided, frames)
    sub = np.s_[::stride, ::stride]
    h, w = np.zeros(TINY.shape)[sub].shape
    small = Intrinsics(
        width=w,
        height=h,
        fx=TINY.fx / stride,
        fy=TINY.fy / stride,
        cx=TINY.cx / stride,
        cy=TINY.cy / stride,
        depth_scale=TINY.depth_scale,
    )
    want = _run(CostmapEngine(small_settings(*ov), small, method), frames, sub)
    np.testing.assert_array_equal(got.occupancy_prob, want.occupancy_prob)
    np.testing.assert_array_equal(got.state, want.state)
    np.testing.assert_array_equal(got.costs, want.costs)
    assert got.low_reliability_ratio == pytest.approx(want.low_reliability_ratio)
    assert np.any(got.state == 1) and np.any(got.state == 0)  # the frames do mark and clear
    acc = strided.accepted_depth_m()
    off_lattice = np.ones(TINY.shape, bool)
    off_lattice[sub] = False
    assert not acc[off_lattice].any() and acc[sub].any()


def test_numba_and_numpy_agree_with_a_stride() -> None:
    frames = _frames(11)
    maps = [
        _run(CostmapEngine(small_settings("rgf.pixel_stride=2"), TINY, "drm_rgf", backend=b), frames)
        for b in ("numba", "numpy")
    ]
    np.testing.assert_array_equal(maps[0].occupancy_prob, maps[1].occupancy_prob)
    np.testing.assert_array_equal(maps[0].state, maps[1].state)


@pytest.mark.parametrize("bad", ["0", "9", "1.5"])
def test_bad_strides_are_refused(bad: str) -> None:
    from glareguard.errors import ConfigError

    with pytest.raises(ConfigError):
        small_settings(f"rgf.pixel_stride={bad}")
