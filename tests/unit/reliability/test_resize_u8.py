import numpy as np
import pytest

from glareguard.services.reliability.resize import resize_bilinear


@pytest.mark.parametrize(
    ("shape", "out_hw"),
    [((480, 848, 3), (240, 320)), ((720, 1280, 3), (240, 320)), ((7, 5, 3), (3, 11)), ((4, 4, 1), (2, 2))],
)
def test_uint8_kernel_equals_float_path(shape: tuple[int, int, int], out_hw: tuple[int, int]) -> None:
    rgb = np.random.default_rng(3).integers(0, 256, shape, dtype=np.uint8)
    fast = resize_bilinear(rgb, *out_hw)
    reference = resize_bilinear(rgb.astype(np.float32), *out_hw)
    assert fast.dtype == np.float32
    assert fast.shape == (*out_hw, shape[2])
    np.testing.assert_array_equal(fast, reference)
