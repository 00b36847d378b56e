"""``GlareProfile.artifact_clock``: "frames" ages artifacts once per rendered frame (the default, as
before); "view" ages them with the camera's travel and turn, so a camera at rest keeps its artifacts."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from glareguard.camera import D435_848x480
from glareguard.errors import InputError
from glareguard.sim import Simulator, make_scene
from glareguard.sim.blobs import BlobField, BlobParams
from glareguard.sim.corruption import ARTIFACT_NAMES, glare_profile

K = D435_848x480.scaled(212, 120)
BLOB_CODES = [ARTIFACT_NAMES.index("spike"), ARTIFACT_NAMES.index("blob_hole")]


def _sim(clock: str) -> Simulator:
    scene = make_scene("corridor", 2)
    prof = replace(glare_profile("corridor", "L2"), artifact_clock=clock)  # type: ignore[arg-type]
    return Simulator(scene, "L2", intrinsics=K, seed=2, profile=prof)


def _blob_pixels(code: np.ndarray) -> np.ndarray:
    return np.isin(code, BLOB_CODES)


def test_a_camera_at_rest_keeps_its_artifacts_on_the_view_clock() -> None:
    sim = _sim("view")
    pose = sim.camera_pose(2.0, 1.0, 0.1)
    first = _blob_pixels(sim.render(pose).artifact_code)
    assert first.mean() > 0.01  # L2 has blobs to keep
    for _ in range(4):
        again = _blob_pixels(sim.render(pose).artifact_code)
        assert np.mean(again != first) < 0.03  # the same blobs (the per-frame noise moves a few edges)
    frames = _sim("frames")
    first_f = _blob_pixels(frames.render(pose).artifact_code)
    later = [_blob_pixels(frames.render(pose).artifact_code) for _ in range(4)]
    assert np.mean(later[-1] != first_f) > 0.15  # the frame clock renews them at rest


def test_moving_a_full_step_per_frame_is_the_frame_clock_exactly() -> None:
    view, frames = _sim("view"), _sim("frames")
    for i in range(5):
        pose = view.camera_pose(1.0 + 0.15 * i, 1.0, 0.0)  # 0.15 m per frame: more than view_step_m
        a, b = view.render(pose), frames.render(pose)
        np.testing.assert_array_equal(a.depth_m, b.depth_m)
        np.testing.assert_array_equal(a.artifact_code, b.artifact_code)
        assert view.frame_index == frames.frame_index == i + 1


def test_blob_steady_state_does_not_depend_on_the_step() -> None:
    counts = {}
    for dt in (1.0, 0.25):
        field = BlobField(BlobParams(rate=2.0, mean_life=10.0), 200, 120, np.random.default_rng(0))
        n = []
        for _ in range(int(400 / dt)):
            field.step(dt)
            n.append(len(field.values))
        counts[dt] = float(np.mean(n[len(n) // 4 :]))
    assert counts[0.25] == pytest.approx(counts[1.0], rel=0.15)
    frozen = BlobField(BlobParams(rate=2.0), 200, 120, np.random.default_rng(1))
    before = frozen.state.copy()
    frozen.step(0.0)
    np.testing.assert_array_equal(frozen.state, before)


def test_an_unknown_clock_is_refused() -> None:
    with pytest.raises(InputError, match="artifact_clock"):
        _sim("seconds")
