import itertools

import numpy as np
import pytest
from scipy.ndimage import median_filter

from glareguard import metrics
from glareguard.camera import D435_848x480
from glareguard.errors import InputError
from glareguard.sim import Simulator, make_scene
from glareguard.sim.corruption import ARTIFACT_NAMES
from glareguard.sim.trajectory import make_trajectory

SMALL = D435_848x480.scaled(212, 120)
SPIKE = ARTIFACT_NAMES.index("spike")


def _run(scene: str, level: str, n: int, seed: int = 0) -> list:  # type: ignore[type-arg]
    sc = make_scene(scene, seed)
    sim = Simulator(sc, level, intrinsics=SMALL, seed=seed)
    traj = make_trajectory(sc, n, seed=seed)
    return [sim.render(sim.camera_pose(*map(float, p))) for p in traj.poses]


def test_frame_contract() -> None:
    (f,) = _run("corridor", "L1", 1)
    assert f.rgb.shape == (120, 212, 3) and f.rgb.dtype == np.uint8
    assert f.depth_m.shape == (120, 212) and f.depth_m.dtype == np.float32
    assert f.depth_gt_m.dtype == np.float32 and f.artifact_code.dtype == np.uint8
    assert f.T_world_camera.shape == (4, 4)
    assert np.all(np.isfinite(f.depth_m)) and f.depth_m.min() >= 0.0
    valid = f.depth_m > 0
    assert f.depth_m[valid].min() >= 0.17 and f.depth_m.max() <= 10.0
    assert f.index == 0


def test_same_seed_identical_frames_and_reset() -> None:
    sc = make_scene("glass", 3)
    a, b = Simulator(sc, "L2", intrinsics=SMALL, seed=4), Simulator(sc, "L2", intrinsics=SMALL, seed=4)
    poses = [a.camera_pose(3.0 + 0.02 * i, 2.0, 0.3) for i in range(3)]
    fa = [a.render(p) for p in poses]
    fb = [b.render(p) for p in poses]
    for x, y in zip(fa, fb, strict=True):
        assert np.array_equal(x.depth_m, y.depth_m) and np.array_equal(x.rgb, y.rgb)
    a.reset()
    assert np.array_equal(a.render(poses[0]).depth_m, fa[0].depth_m)
    other = Simulator(sc, "L2", intrinsics=SMALL, seed=5).render(poses[0])
    assert not np.array_equal(other.depth_m, fa[0].depth_m)


def test_camera_pose_convention() -> None:
    sim = Simulator(make_scene("corridor", 0), "L0", intrinsics=SMALL)
    t = sim.camera_pose(1.0, 2.0, np.pi / 2)
    assert t[:3, 3].tolist() == pytest.approx([1.0, 2.0, 0.3])
    # Optical z looks along the robot heading (+y here), pitched 10 deg down; x points right (+x world).
    assert t[:3, 2].tolist() == pytest.approx(
        [0.0, np.cos(np.deg2rad(10)), -np.sin(np.deg2rad(10))], abs=1e-9
    )
    assert t[:3, 0].tolist() == pytest.approx([1.0, 0.0, 0.0], abs=1e-9)
    assert t[2, 1] < 0  # image y (down) has a downward world component


@pytest.mark.parametrize(
    "kwargs",
    [
        {"glare": "L3"},
        {"glare": "L1", "seed": -1},
        {"glare": "L1", "camera_height_m": 0.0},
        {"glare": "L1", "camera_pitch_deg": -90.0},
    ],
)
def test_bad_arguments(kwargs: dict) -> None:  # type: ignore[type-arg]
    with pytest.raises(InputError):
        Simulator(make_scene("corridor", 0), intrinsics=SMALL, **kwargs)


def test_bad_pose() -> None:
    sim = Simulator(make_scene("corridor", 0), "L1", intrinsics=SMALL)
    with pytest.raises(InputError):
        sim.render(np.full((4, 4), np.nan))
    with pytest.raises(InputError):
        sim.render(np.eye(3))


def test_glare_levels_order_corruption() -> None:
    rates = {}
    for level in ("L0", "L2"):
        s = metrics.EMPTY_DEPTH_STATS
        for f in _run("corridor", level, 6):
            s = s + metrics.depth_corruption_stats(f.depth_m, f.depth_gt_m)
        rates[level] = s
    assert rates["L0"].hole_rate < 0.08 and rates["L0"].spike_rate < 0.03
    assert rates["L2"].hole_rate > 3 * rates["L0"].hole_rate
    assert rates["L2"].spike_rate > 5 * max(rates["L0"].spike_rate, 1e-3)


def test_artifacts_persist_and_survive_filters() -> None:
    frames = _run("window", "L2", 6, seed=1)
    masks = [f.artifact_code == SPIKE for f in frames]
    # Persistence: most spike pixels of a frame are spikes again in the next one (image-anchored blobs).
    overlap = [np.sum(a & b) / max(np.sum(a), 1) for a, b in itertools.pairwise(masks)]
    assert np.mean(overlap) > 0.5
    # A temporal "valid in 2 of the last 4" rule keeps most of them.
    last4 = np.sum(masks[-4:], axis=0)
    assert np.sum((last4 >= 2) & masks[-1]) / max(masks[-1].sum(), 1) > 0.7
    # A 5x5 median keeps a large share of the spike pixels (blobs are wider than the kernel).
    f = frames[-1]
    med = median_filter(f.depth_m, size=5, mode="nearest")
    err = np.abs(med - f.depth_gt_m)
    still = masks[-1] & (med > 0) & (err > np.maximum(0.05, 0.05 * f.depth_gt_m))
    assert still.sum() / max(masks[-1].sum(), 1) > 0.3


def test_glass_see_through_at_l2() -> None:
    frames = _run("glass", "L2", 4, seed=2)
    code = np.concatenate([f.artifact_code.ravel() for f in frames])
    assert np.any(code == ARTIFACT_NAMES.index("glass_see_through")) or np.any(
        code == ARTIFACT_NAMES.index("glass_hole")
    )


def test_depth_error_does_not_depend_on_stream_resolution() -> None:
    # Matching noise and quantisation are native-px quantities: a 424 x 240 stream (the evaluation's)
    # stands in for the native stream decimated, so its depth errors match 848 x 480. Specified in
    # stream px instead, they made the half-resolution RMSE 1.5x the native one on these frames.
    from glareguard.sim.stats import run_stats

    native = run_stats("corridor", "L0", 6, seed=3).depth
    half = run_stats("corridor", "L0", 6, seed=3, intrinsics=D435_848x480.scaled(424, 240)).depth
    assert 0.75 < half.rmse_m / native.rmse_m < 1.33
    assert abs(half.hole_rate - native.hole_rate) < 0.01
