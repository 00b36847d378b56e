import numpy as np
import pytest

from glareguard.camera import Intrinsics
from glareguard.errors import InputError
from services.fusion.engine import CostmapEngine
from services.fusion.settings import FusionSettings, GridSettings, RgfSettings
from services.fusion.variants import VariantEngine, rate_update

K = Intrinsics(width=8, height=6, fx=4.0, fy=4.0, cx=4.0, cy=3.0, depth_scale=1000.0)


def test_rate_update_hand_computed():
    lam = 0.85
    p = np.array([[0.5, 0.5, 0.4]], np.float32)
    # Paper update: marked with R = 0.6 -> 0.85*0.5 + 0.15*0.6 = 0.515; cleared -> 0.425; unobserved.
    p_paper = np.array([[0.515, 0.425, 0.4]], np.float32)
    observed = np.array([[True, True, False]])
    out = rate_update(p, p_paper, observed, lam)
    # Variant: marked p + 0.15 * 0.6 * (1 - 0.5) = 0.545; cleared as the paper; unobserved kept.
    assert out[0, 0] == pytest.approx(0.545, abs=1e-6)
    assert out[0, 1] == pytest.approx(0.425, abs=1e-7)
    assert out[0, 2] == pytest.approx(0.4)


def _wall_frame():
    # A camera at the origin looking along +x (optical z) at a wall 2 m ahead; every pixel hits it.
    T = np.array([[0, 0, 1, 0], [-1, 0, 0, 0], [0, -1, 0, 1.0], [0, 0, 0, 1]], np.float64)
    depth = np.full((6, 8), 2.0, np.float32)
    return depth, T


def test_variant_marks_what_the_paper_rule_caps():
    fs = FusionSettings(grid=GridSettings(size_m=6.0))
    paper = CostmapEngine(fs, K, "drm_rgf")
    variant = VariantEngine(fs, K, "rate")
    depth, T = _wall_frame()
    rel = np.full((6, 8), 0.6, np.float32)  # above tau_R, below T_on
    for _ in range(60):
        a = paper.update(depth, T, rel)
        b = variant.update(depth, T, rel)
    assert a.occupancy_prob.max() == pytest.approx(0.6, abs=1e-3)  # Eq. 3: capped at R
    assert (a.state == 1).sum() == 0
    assert b.occupancy_prob.max() > 0.95 and (b.state == 1).sum() > 0
    # Same cells observed (same projection and rays).
    assert np.array_equal(a.state != -1, b.state != -1)


def test_variant_keeps_the_gate():
    fs = FusionSettings(grid=GridSettings(size_m=6.0))
    variant = VariantEngine(fs, K, "rate")
    depth, T = _wall_frame()
    snap = variant.update(depth, T, np.full((6, 8), 0.2, np.float32))
    assert (snap.state != -1).sum() == 0  # R < tau_R: neither marks nor clears


def test_variant_bad_args():
    with pytest.raises(InputError):
        VariantEngine(FusionSettings(), K, "nope")
    with pytest.raises(InputError):
        VariantEngine(FusionSettings(rgf=RgfSettings(mode="gate_only")), K, "rate")
