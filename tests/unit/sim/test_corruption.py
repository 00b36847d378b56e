import numpy as np
import pytest

from glareguard.errors import InputError
from glareguard.sim.blobs import BlobField, BlobParams, value_noise
from glareguard.sim.corruption import GLARE_LEVELS, glare_profile
from glareguard.sim.corruption.glass import glass_return
from glareguard.sim.corruption.multipath import spike_offset
from glareguard.sim.corruption.noise import BASELINE_M, stereo_depth
from glareguard.sim.corruption.specular import specular_effect
from glareguard.sim.corruption.sunlight import sun_effect

FB = 426.0 * BASELINE_M


def test_noise_rms_grows_with_range_squared() -> None:
    rng = np.random.default_rng(0)
    n = rng.standard_normal(4000)
    sigma = 0.08
    stds = {}
    for z in (2.0, 4.0):
        d = np.array([stereo_depth(z, FB, 0.0, sigma, float(x), 0.0) for x in n])
        stds[z] = d.std()
        # sigma_z = z^2 sigma_d / (f b)
        assert stds[z] == pytest.approx(z * z * sigma / FB, rel=0.1)
    assert stds[4.0] / stds[2.0] == pytest.approx(4.0, rel=0.15)


def test_disparity_quantisation_terraces() -> None:
    z = np.linspace(5.0, 6.0, 200)
    d = np.array([stereo_depth(float(v), FB, 0.0, 0.0, 0.0, 1.0 / 8.0) for v in z])
    disparities = FB / d
    assert np.allclose(disparities * 8, np.round(disparities * 8), atol=1e-6)
    assert len(np.unique(np.round(d, 6))) < 20


def test_positive_offset_shortens_depth() -> None:
    assert stereo_depth(3.0, FB, 4.0, 0.0, 0.0, 0.0) < 2.0  # a phantom: less than 2/3 of the range
    assert stereo_depth(3.0, FB, -2.0, 0.0, 0.0, 0.0) > 3.0
    assert stereo_depth(3.0, FB, -10.0, 0.0, 0.0, 0.0) == 0.0  # disparity <= 0: no depth


def test_spike_offset_exponent() -> None:
    assert spike_offset(1.0, 0.0, 0.5, 40.0, 0.0, 2.0) == pytest.approx(1.0)
    assert spike_offset(1.0, 0.0, 0.5, 40.0, 1.0, 2.0) == pytest.approx(4.0)
    # Glossy floors: too-short offsets are amplified, too-long ones are not.
    assert spike_offset(1.0, 1.0, 0.5, 10.0, 1.0, 2.0) == pytest.approx(2.0)
    assert spike_offset(-1.0, 1.0, 0.5, 10.0, 1.0, 2.0) == pytest.approx(-1.0)


@pytest.mark.parametrize(
    ("value", "fb", "expected_px"), [(20.0, FB, 8.0), (-20.0, FB, -8.0), (3.0, FB, 3.0), (20.0, FB / 2, 4.0)]
)
def test_spike_offset_is_bounded_in_native_pixels(value: float, fb: float, expected_px: float) -> None:
    # within 0.5: the ramp factor is 1; at half resolution the native 8 px bound is 4 px.
    assert spike_offset(value, 0.0, 0.5, fb / 2.0, 0.0, 1.0, fb, 8.0) == pytest.approx(expected_px)


def test_bounded_offsets_keep_floor_phantoms_beyond_the_stop_box() -> None:
    # Camera 0.3 m above the floor: a floor point at range z shortened to z' rises h (1 - z'/z).
    worst = []
    for z in np.linspace(0.4, 10.0, 200):
        zm = stereo_depth(float(z), FB, spike_offset(1e6, 1.0, 1.0, FB / z, 0.0, 1.5, FB, 8.0), 0.0, 0.0, 0.0)
        if 0.3 * (1.0 - zm / z) >= 0.1:
            worst.append(zm)
    assert worst and min(worst) > 0.85


@pytest.mark.parametrize("exponent", [0.0, 0.5, 1.0])
def test_spike_depth_error_does_not_depend_on_resolution(exponent: float) -> None:
    # The same surface at 2.5 m in the native stream and at half resolution (f b halved).
    z = 2.5
    depths = []
    for fb in (FB, FB / 2):
        off = spike_offset(1.5, 0.0, 0.5, fb / z, exponent, 2.0, fb)
        depths.append(stereo_depth(z, fb, off, 0.0, 0.0, 0.0))
    assert depths[0] < z
    assert depths[1] == pytest.approx(depths[0], rel=1e-9)


NO_GAP = 1e30  # panes: no gap rule


def test_glass_return_modes() -> None:
    # Reflection wins when the glint is bright; else see-through where lf < see; hole next; else the pane.
    # The last two arguments: the pane field 0.8 above the mirror share 0.3, so no mirror patch.
    assert glass_return(2.0, 5.0, 4.0, 10.0, 0.9, 0.5, 0.3, 0.2, 1.0, 0.8, 0.3, 9.0, NO_GAP) == 4.0
    assert glass_return(2.0, 5.0, 4.0, 0.0, 0.1, 0.5, 0.3, 0.2, 1.0, 0.8, 0.3, 9.0, NO_GAP) == 5.0
    assert glass_return(2.0, 5.0, 4.0, 0.0, 0.4, 0.5, 0.3, 0.2, 1.0, 0.8, 0.3, 9.0, NO_GAP) == 0.0
    assert glass_return(2.0, 5.0, 4.0, 0.0, 0.9, 0.5, 0.3, 0.2, 1.0, 0.8, 0.3, 9.0, NO_GAP) == 2.0
    # Inside a mirror patch (field below the share) the mirror image wins over every other mode.
    for lf in (0.1, 0.4, 0.9):
        assert glass_return(2.0, 5.0, 4.0, 0.0, lf, 0.5, 0.3, 0.2, 1.0, 0.2, 0.3, 9.0, NO_GAP) == 4.0
    # ... but not a mirror image 2.0 m behind the pane, beyond a reach of 1.5 m: see-through then
    assert glass_return(2.0, 5.0, 4.0, 0.0, 0.1, 0.5, 0.3, 0.2, 1.0, 0.2, 0.3, 1.5, NO_GAP) == 5.0
    # ... unless there is no mirror image (the reflected ray left the room within range: 0).
    assert glass_return(2.0, 5.0, 0.0, 0.0, 0.9, 0.5, 0.3, 0.2, 1.0, 0.2, 0.3, 9.0, NO_GAP) == 2.0


def test_glass_return_behind_curved_glass_sees_through_only_near_surfaces() -> None:
    # A bottle at 0.60 m: the cloth 4 cm behind reads through (too far); 30 cm behind is a hole.
    args = (0.0, 0.0, 0.1, 0.5, 0.3, 0.2, 1.0, 0.8, 0.3, 9.0, 0.08)
    assert glass_return(0.60, 0.64, *args) == 0.64
    assert glass_return(0.60, 0.90, *args) == 0.0
    # The threshold varies with the second field between 0.6 and 1.4 times the gap.
    near = (0.0, 0.0, 0.1, 0.0, 0.3, 0.2, 1.0, 0.8, 0.3, 9.0, 0.08)
    far = (0.0, 0.0, 0.1, 1.0, 0.3, 0.2, 1.0, 0.8, 0.3, 9.0, 0.08)
    assert glass_return(0.60, 0.66, *near) == 0.0 and glass_return(0.60, 0.66, *far) == 0.66


def test_specular_and_sun_effects() -> None:
    assert specular_effect(2.0, 0.5, 1.0, 0.5) == 1
    assert specular_effect(0.7, 0.5, 1.0, 0.5) == 2
    assert specular_effect(0.1, 0.5, 1.0, 0.5) == 0
    assert sun_effect(0.0, 0.5, 0.5, 0.3, 0.0) == 0
    assert sun_effect(1.0, 0.5, 0.5, 0.3, 0.9) == 1
    assert sun_effect(0.3, 0.5, 0.5, 0.3, 0.01) == 2
    assert sun_effect(0.3, 0.5, 0.5, 0.3, 0.99) == 3


def test_blob_sizes_are_heavy_tailed_and_persistent() -> None:
    p = BlobParams(rate=50.0, mean_life=8.0, r_min_px=4.0, r_max_px=1e6, alpha=1.5)
    field = BlobField(p, 848, 480, np.random.default_rng(0))
    r = field.state[:, 2]
    assert len(r) > 200 and r.min() >= 4.0
    # Pareto: P(r > 4 r_min) = 4^-alpha = 0.125.
    assert np.mean(r > 16.0) == pytest.approx(4.0**-1.5, abs=0.05)
    ids = field.state[:, 0].copy()
    field.step()
    survivors = np.isin(field.state[:, 0] - field.state[:, 8], ids).sum()
    assert survivors > 0.7 * len(ids)  # lifetimes ~8 frames: most survive one step


def test_blob_render_marks_ellipse() -> None:
    field = BlobField(BlobParams(rate=0.0), 64, 48, np.random.default_rng(0))
    field.state = np.array([[32.0, 24.0, 10.0, 10.0, 0.0, 5.0, 10.0, 2.0, 0.0, 0.0]])
    out = np.empty((48, 64), np.int32)
    field.render(np.full((48, 64), 0.5, np.float32), out)
    assert out[24, 32] == 0 and out[24, 40] == 0
    assert out[0, 0] == -1 and out[24, 44] == -1


def test_value_noise_uniform() -> None:
    a = value_noise(200, 100, 10.0, np.random.default_rng(0), uniform=True)
    assert a.shape == (100, 200)
    assert np.quantile(a, 0.25) == pytest.approx(0.25, abs=0.01)
    # Smooth: neighbours are close (white uniform noise would give a mean |difference| of 1/3).
    assert np.abs(np.diff(a, axis=1)).mean() < 0.1


def test_profiles_escalate() -> None:
    for scene in ("corridor", "glass", "window"):
        p0, p1, p2 = (glare_profile(scene, lv) for lv in GLARE_LEVELS)
        assert p0.spike_blobs.rate < p1.spike_blobs.rate < p2.spike_blobs.rate
        assert p0.sun <= p1.sun <= p2.sun
    with pytest.raises(InputError):
        glare_profile("corridor", "L9")
