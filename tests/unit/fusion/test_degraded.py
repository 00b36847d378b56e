from __future__ import annotations

import numpy as np
import pytest

from glareguard.camera import Intrinsics
from glareguard.errors import ConfigError, InputError
from glareguard.services.fusion.degraded import DegradedMonitor, path_counts, path_gated_ratio, pixel_step
from glareguard.services.fusion.engine import CostmapEngine
from glareguard.services.fusion.settings import DegradedSettings, FusionSettings

from .helpers import TINY, level_pose, single_pixel, small_settings


def test_ratio_denominators() -> None:
    m = DegradedMonitor(DegradedSettings())
    assert m.ratio(n_low_valid=30, n_valid=100, n_low_all=80, n_pixels=200) == 0.3
    assert m.ratio(0, 0, 0, 200) == 1.0  # no valid pixel: nothing trustworthy
    a = DegradedMonitor(DegradedSettings(denominator="all"))
    assert a.ratio(30, 100, 80, 200) == 0.4


def test_smoothing_with_on_off_hysteresis() -> None:
    m = DegradedMonitor(DegradedSettings(alpha=0.5, on_ratio=0.5, off_ratio=0.35, release_frames=0))
    seq = [0.2, 1.0, 0.8, 0.3, 0.3, 0.3]
    # s: 0.2, 0.6 (on), 0.7, 0.5, 0.4 (still on: >= 0.35), 0.35 (still on), then 0.0 -> 0.175 off
    expected = [(0.2, False), (0.6, True), (0.7, True), (0.5, True), (0.4, True), (0.35, True)]
    for r, (s, on) in zip(seq, expected, strict=True):
        st = m.update(r)
        assert st.smoothed == pytest.approx(s)
        assert st.degraded is on
    st = m.update(0.0)
    assert st.smoothed == pytest.approx(0.175) and st.degraded is False
    m.reset()
    assert m.smoothed is None and not m.degraded


IMAGE = (
    "degraded.trigger=image",
    "degraded.on_ratio=0.5",
    "degraded.off_ratio=0.35",
    "degraded.release_frames=0",
)


def test_engine_reports_ratio_of_valid_pixels() -> None:
    eng = CostmapEngine(small_settings("degraded.alpha=1.0", *IMAGE), TINY)
    depth = np.zeros(TINY.shape, np.float32)
    depth[:, :8] = 2.0  # 96 valid pixels
    rel = np.ones(TINY.shape, np.float32)
    rel[:6, :8] = 0.1  # 48 of them unreliable; holes' reliability does not count
    rel[:, 8:] = 0.0
    snap = eng.update(depth, level_pose(0.05, 0.05, 1.0), rel)
    assert snap.low_reliability_ratio == 0.5
    assert snap.degraded is True
    rel[:6, :8] = 1.0
    snap = eng.update(depth, level_pose(0.05, 0.05, 1.0), rel)
    assert snap.low_reliability_ratio == 0.0
    assert snap.degraded is False


# -- the path trigger ---------------------------------------------------------------------------
# small_settings: 0.1 m cells, so the default path (1.2 m x 2 x 0.3 m) is 12 x 6 = 72 cells.
PATH_CELLS = 72


def _path_settings(*overrides: str) -> FusionSettings:
    return small_settings(
        "degraded.trigger=path",
        "degraded.on_ratio=0.05",
        "degraded.off_ratio=0.035",
        "degraded.release_frames=0",
        *overrides,
    )


def _ratio(depth: np.ndarray, rel: np.ndarray, pose: np.ndarray, *overrides: str) -> float:
    return path_gated_ratio(depth, rel, pose, TINY, _path_settings(*overrides))


POSE = level_pose(0.05, 0.05, 0.5)  # camera 0.5 m high looking along +x, cell centres off the edges


def test_path_counts_one_rejected_pixel_ahead() -> None:
    depth = single_pixel(1.0)  # straight ahead, 1.0 m: on the path, 0.5 m high (in the band)
    low = np.full(TINY.shape, 0.1, np.float32)
    c = path_counts(depth, low, POSE, TINY, _path_settings())
    assert (c.n_path_cells, c.n_gated_only, c.n_gated_cells, c.n_accepted_cells) == (PATH_CELLS, 1, 1, 0)
    assert c.ratio == pytest.approx(1 / PATH_CELLS)
    # The same pixel vouched for (R >= tau_R = 0.3): nothing unconfirmed on the path.
    assert _ratio(depth, np.full(TINY.shape, 0.3, np.float32), POSE) == 0.0


def test_path_ignores_pixels_off_the_path() -> None:
    low = np.full(TINY.shape, 0.1, np.float32)
    assert _ratio(single_pixel(1.5), low, POSE) == 0.0  # beyond path_length_m = 1.2
    assert _ratio(single_pixel(1.0, u=3), low, POSE) == 0.0  # 0.5 m to the side, half width 0.3
    assert _ratio(single_pixel(1.0), low, level_pose(0.05, 0.05, 2.5)) == 0.0  # 2.5 m high: above the band
    assert _ratio(single_pixel(1.0), low, level_pose(0.05, 0.05, 0.5, yaw_rad=np.pi / 2)) > 0.0  # heading
    # A longer path reaches the 1.5 m pixel.
    assert _ratio(single_pixel(1.5), low, POSE, "degraded.path_length_m=2.0") == pytest.approx(1 / 120)


def test_path_cell_with_an_accepted_pixel_does_not_count() -> None:
    depth = np.zeros(TINY.shape, np.float32)
    depth[6, 8] = depth[7, 8] = 1.0  # two pixels 0.1 m apart in height: the same cell
    rel = np.full(TINY.shape, 0.1, np.float32)
    assert _ratio(depth, rel, POSE) == pytest.approx(1 / PATH_CELLS)
    rel[7, 8] = 0.9
    c = path_counts(depth, rel, POSE, TINY, _path_settings())
    assert (c.n_gated_cells, c.n_accepted_cells, c.n_gated_only) == (1, 1, 0)


def test_path_wall_ahead_counts_the_cells_it_covers() -> None:
    depth = np.full(TINY.shape, 1.0, np.float32)  # a wall 1 m ahead across the whole view
    rel = np.full(TINY.shape, 0.1, np.float32)
    # The wall's points sit at lateral offsets (8 - u) / 10 m; with a 0.25 m half width u = 6..10 are
    # on the path: 5 cells across (y = 0.25 .. -0.15) of a 12 x 5 cell path.
    narrow = "degraded.path_half_width_m=0.25"
    assert _ratio(depth, rel, POSE, narrow) == pytest.approx(5 / 60)
    rel[:, 9:] = 0.9  # u = 9, 10 vouched for: their two cells leave the count
    assert _ratio(depth, rel, POSE, narrow) == pytest.approx(3 / 60)


def test_path_blind_frame_counts_as_fully_unreliable() -> None:
    rel = np.full(TINY.shape, 0.9, np.float32)
    assert _ratio(np.zeros(TINY.shape, np.float32), rel, POSE) == 1.0
    assert _ratio(np.full(TINY.shape, 12.0, np.float32), rel, POSE) == 1.0  # all out of range


def test_path_vertical_camera_has_no_path() -> None:
    down = np.eye(4)
    down[:3, 0], down[:3, 1], down[:3, 2] = [0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]
    down[:3, 3] = [0.05, 0.05, 1.0]
    c = path_counts(
        np.full(TINY.shape, 0.9, np.float32), np.zeros(TINY.shape, np.float32), down, TINY, _path_settings()
    )
    assert c.n_valid > 0 and c.ratio == 0.0


def test_path_counts_do_not_depend_on_resolution() -> None:
    big = Intrinsics(width=32, height=24, fx=20.0, fy=20.0, cx=16.0, cy=12.0)  # even columns = TINY's rays
    depth = np.full(TINY.shape, 1.0, np.float32)
    depth[:, :4] = 0.0
    rel = np.full(TINY.shape, 0.1, np.float32)
    rel[:, 10:] = 0.8
    small = path_counts(depth, rel, POSE, TINY, _path_settings())
    up = path_counts(
        np.repeat(np.repeat(depth, 2, 0), 2, 1),
        np.repeat(np.repeat(rel, 2, 0), 2, 1),
        POSE,
        big,
        _path_settings("degraded.path_max_width_px=16"),
    )
    assert small == up and small.n_gated_only > 0
    assert pixel_step(848, 424) == 2 and pixel_step(424, 424) == 1 and pixel_step(425, 424) == 2
    assert pixel_step(16, 424) == 1


@pytest.mark.parametrize(
    ("depth", "rel", "pose", "match"),
    [
        (np.zeros((5, 5), np.float32), np.zeros(TINY.shape, np.float32), POSE, "depth_m"),
        (single_pixel(1.0), np.zeros((5, 5), np.float32), POSE, "reliability"),
        (np.full(TINY.shape, np.nan, np.float32), np.zeros(TINY.shape, np.float32), POSE, "depth_m"),
        (single_pixel(1.0), np.full(TINY.shape, 1.5, np.float32), POSE, "reliability"),
        (single_pixel(1.0), np.zeros(TINY.shape, np.float32), 2.0 * POSE, "T_world_camera"),
        (single_pixel(1.0), np.zeros(TINY.shape, np.float32), POSE[:3], "T_world_camera"),
    ],
)
def test_path_bad_input_raises(depth: object, rel: object, pose: object, match: str) -> None:
    with pytest.raises(InputError, match=match):
        path_counts(depth, rel, pose, TINY, _path_settings())  # type: ignore[arg-type]


def test_path_settings_are_checked() -> None:
    with pytest.raises(ConfigError, match="trigger"):
        small_settings("degraded.trigger=map")
    with pytest.raises(ConfigError, match="path_length_m"):
        small_settings("degraded.path_length_m=0")
    with pytest.raises(ConfigError, match="path_max_width_px"):
        small_settings("degraded.path_max_width_px=0")
    # The path trigger is the default; the original image rule stays selectable by settings.
    d = DegradedSettings()
    assert (d.trigger, d.on_ratio, d.off_ratio, d.release_frames, d.alpha) == ("path", 0.05, 0.035, 60, 0.2)
    img = small_settings(*IMAGE).degraded
    assert (img.trigger, img.on_ratio, img.off_ratio, img.release_frames) == ("image", 0.5, 0.35, 0)


def test_engine_feeds_the_path_ratio_to_the_monitor() -> None:
    eng = CostmapEngine(_path_settings("degraded.alpha=1.0", "degraded.path_half_width_m=0.25"), TINY)
    depth = np.full(TINY.shape, 1.0, np.float32)
    rel = np.full(TINY.shape, 0.1, np.float32)
    snap = eng.update(depth, POSE, rel)
    assert snap.low_reliability_ratio == pytest.approx(5 / 60) and snap.degraded is True
    rel[...] = 0.9
    snap = eng.update(depth, POSE, rel)
    assert snap.low_reliability_ratio == 0.0 and snap.degraded is False
    # An ungated frame still enters as fully unreliable.
    snap = eng.update(depth, POSE, None, ungated=True)
    assert snap.low_reliability_ratio == 1.0 and snap.degraded is True
    # The image trigger on the same frames gives the image ratio (all valid pixels low: 1.0).
    img = CostmapEngine(small_settings("degraded.alpha=1.0", *IMAGE), TINY)
    assert img.update(depth, POSE, np.full(TINY.shape, 0.1, np.float32)).low_reliability_ratio == 1.0


def test_path_smoothing_and_hysteresis() -> None:
    m = DegradedMonitor(_path_settings("degraded.alpha=0.5").degraded)
    states = [m.update(r).degraded for r in (0.0, 0.12, 0.04, 0.03, 0.0)]
    # s: 0, 0.06 (on), 0.05, 0.04 (>= 0.035: on), 0.02 (off)
    assert states == [False, True, True, True, False]


def test_release_frames_hold_the_mode_through_flicker() -> None:
    cfg = DegradedSettings(alpha=1.0, on_ratio=0.5, off_ratio=0.3, release_frames=2)
    m = DegradedMonitor(cfg)
    seq = [0.6, 0.1, 0.1, 0.6, 0.1, 0.1, 0.1, 0.4, 0.6]
    # on; 1st and 2nd frame below (held); back above (count restarts); 3 below: off on the 3rd;
    # 0.4 is below on_ratio (stays off); 0.6 on again.
    assert [m.update(r).degraded for r in seq] == [True, True, True, True, True, True, False, False, True]
    m.reset()
    assert m.update(0.1).degraded is False
    with pytest.raises(ValueError, match="release_frames"):
        DegradedSettings(release_frames=-1)
    # release_frames = 0 is the plain hysteresis
    plain = DegradedMonitor(DegradedSettings(alpha=1.0, on_ratio=0.5, off_ratio=0.3, release_frames=0))
    assert [plain.update(r).degraded for r in (0.6, 0.35, 0.2, 0.6)] == [True, True, False, True]


def test_path_kernel_matches_the_numpy_reference() -> None:
    """The compiled path counts against path_counts_numpy on a D435-sized frame: random depth with holes,
    border depths (the range limits and the reach bound in float32), random R and tilted poses."""
    from glareguard.camera import D435_848x480 as k
    from glareguard.services.fusion.degraded import path_counts_numpy

    rng = np.random.default_rng(11)
    settings = FusionSettings()
    s = settings.sensor
    for trial in range(12):
        depth = (rng.random((k.height, k.width)) * 6.0).astype(np.float32)
        depth[rng.random(depth.shape) < 0.15] = 0.0
        depth[0, :40] = np.float32(s.range_min_m)
        depth[1, :40] = np.float32(s.range_max_m)
        rel = rng.random(depth.shape).astype(np.float32)
        rel[2, :40] = np.float32(settings.rgf.tau_r)
        pose = level_pose(
            float(rng.uniform(-3, 3)), float(rng.uniform(-3, 3)), 0.3, float(rng.uniform(-3, 3))
        )
        if trial % 3 == 1:  # pitched down 10 degrees about the camera's x axis
            c, sn = np.cos(0.17), np.sin(0.17)
            pose[:3, :3] = pose[:3, :3] @ np.array([[1, 0, 0], [0, c, -sn], [0, sn, c]])
        want = path_counts_numpy(depth, rel, pose, k, settings)
        got = path_counts(depth, rel, pose, k, settings)
        assert got == want
        assert trial % 3 == 1 or want.n_gated_cells > 0  # the frames do reach the path
