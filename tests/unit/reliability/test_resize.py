"""Half-pixel nearest and bilinear resizing, checked by hand."""

from __future__ import annotations

import numpy as np
import pytest

from glareguard.errors import InputError
from glareguard.services.reliability.resize import resize_bilinear, resize_nearest


def test_nearest_picks_half_pixel_centres() -> None:
    a = np.arange(8, dtype=np.float32).reshape(2, 4)
    # output col j samples source floor((j + 0.5) * 2): cols 1 and 3
    np.testing.assert_array_equal(resize_nearest(a, 1, 2), [[5.0, 7.0]])


def test_nearest_never_smears_holes() -> None:
    d = np.array([[0.0, 2.0], [2.0, 0.0]], dtype=np.float32)
    out = resize_nearest(d, 4, 4)
    assert set(np.unique(out)) == {0.0, 2.0}


def test_bilinear_upsample_matches_hand_values() -> None:
    a = np.array([[0.0, 1.0]], dtype=np.float32)
    # src x = (j + 0.5) / 2 - 0.5 -> -0.25 (clamped to 0), 0.25, 0.75, 1.25 (clamped to 1)
    np.testing.assert_allclose(resize_bilinear(a, 1, 4), [[0.0, 0.25, 0.75, 1.0]])


def test_bilinear_rgb_keeps_channels_and_constant() -> None:
    img = np.full((6, 10, 3), 77, dtype=np.uint8)
    out = resize_bilinear(img, 3, 4)
    assert out.shape == (3, 4, 3) and out.dtype == np.float32
    np.testing.assert_allclose(out, 77.0)


def test_identity_size_returns_same_values() -> None:
    a = np.random.default_rng(0).random((5, 7)).astype(np.float32)
    np.testing.assert_array_equal(resize_bilinear(a, 5, 7), a)
    np.testing.assert_array_equal(resize_nearest(a, 5, 7), a)


@pytest.mark.parametrize("shape", [(4,), (2, 2, 2, 2)])
def test_bad_shapes(shape: tuple[int, ...]) -> None:
    with pytest.raises(InputError):
        resize_bilinear(np.zeros(shape, np.float32), 2, 2)
    with pytest.raises(InputError):
        resize_nearest(np.zeros(shape, np.float32), 2, 2)


def test_bad_target_size() -> None:
    with pytest.raises(InputError):
        resize_nearest(np.zeros((2, 2), np.float32), 0, 2)


@pytest.mark.parametrize(
    ("shape", "size"), [((240, 320), (480, 848)), ((7, 5), (13, 4)), ((480, 848), (240, 320))]
)
def test_the_2d_kernel_gives_the_numpy_blend_bit_for_bit(
    shape: tuple[int, int], size: tuple[int, int]
) -> None:
    from glareguard.services.reliability.resize import _linear_taps

    img = np.random.default_rng(1).random(shape).astype(np.float32)
    r0, r1, wr = _linear_taps(shape[0], size[0])
    c0, c1, wc = _linear_taps(shape[1], size[1])
    rows = img[r0] + (img[r1] - img[r0]) * wr[:, None]
    expected = (rows[:, c0] + (rows[:, c1] - rows[:, c0]) * wc[None, :]).astype(np.float32)
    assert np.array_equal(resize_bilinear(img, *size), expected)
