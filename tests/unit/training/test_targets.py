"""sigma(d), soft and binary targets, loss weights: hand-computed values."""

from __future__ import annotations

import numpy as np
import pytest

from glareguard.errors import InputError
from glareguard.reference.sigma import SigmaModel
from glareguard.reference.targets import binary_target, soft_target, target_weight


def test_sigma_follows_d435_rms_formula() -> None:
    s = SigmaModel()
    d = np.array([0.0, 1.0, 2.0, 4.0], dtype=np.float32)
    k = 0.08 / (426.0 * 0.05)
    np.testing.assert_allclose(s(d), [0.005, k + 0.005, 4 * k + 0.005, 16 * k + 0.005], rtol=1e-6)
    assert s(d).dtype == np.float32


def test_soft_target_eq1() -> None:
    sig = SigmaModel(floor_m=0.0, subpixel=0.08)
    ref = np.array([[2.0, 2.0, 2.0, 0.0]], dtype=np.float32)
    depth = np.array([[2.0, 2.05, 0.0, 1.0]], dtype=np.float32)
    s2 = 4 * 0.08 / (426 * 0.05)
    t = soft_target(depth, ref, sig)
    np.testing.assert_allclose(t[0, :3], [1.0, np.exp(-0.05 / s2), 0.0], rtol=1e-5)
    assert t[0, 3] == 0.0  # valid depth without a reference: unlabelled (weight 0), value 0
    np.testing.assert_array_equal(target_weight(depth, ref), [[1, 1, 1, 0]])


def test_binary_target_uses_k_sigma() -> None:
    sig = SigmaModel()
    ref = np.full((1, 3), 2.0, dtype=np.float32)
    s2 = float(sig(np.float32(2.0)))
    depth = np.array([[2.0 + 2.9 * s2, 2.0 + 3.1 * s2, 0.0]], dtype=np.float32)
    np.testing.assert_array_equal(binary_target(depth, ref, sig, k=3.0), [[1, 0, 0]])


@pytest.mark.parametrize(
    "depth",
    [
        np.zeros((2, 3), dtype=np.float64) + np.nan,
        -np.ones((2, 3), dtype=np.float32),
        np.zeros((2, 3, 1), dtype=np.float32),
        np.zeros((2, 3), dtype=np.uint16),
    ],
)
def test_bad_depth_is_input_error(depth: np.ndarray) -> None:
    ref = np.ones((2, 3), dtype=np.float32)
    with pytest.raises(InputError):
        soft_target(depth, ref)


def test_shape_mismatch() -> None:
    with pytest.raises(InputError):
        soft_target(np.ones((2, 3), np.float32), np.ones((3, 2), np.float32))
