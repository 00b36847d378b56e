"""The reliability service's per-frame array work, each in one compiled pass.

``fill_input``: DRM-Net's input tensor (RGB bilinear, depth and |depth change| nearest).
``upsample_quantised``: the network output, bilinearly upsampled to the depth resolution, straight to
the wire's uint8/uint16 (no full-resolution float map in between).

``fill_input`` writes exactly what the numpy recipe of ``estimator.preprocess`` computes (same
resize taps from ``resize.py``, same float32 operations in the same order), so switching between the
two changes no reliability value. It reads depth either as float32 metres or straight from the wire's
uint16 units (``unit_m`` = 1 / depth_scale): the service then never converts a whole frame to float,
and uint16 needs no NaN or sign checks.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numba
import numpy as np
import numpy.typing as npt

from glareguard.services.reliability.resize import _linear_taps, _nearest_index

F32 = npt.NDArray[np.float32]
IntpArray = npt.NDArray[np.intp]


@lru_cache(maxsize=16)
def nearest_taps(height_in: int, width_in: int, height: int, width: int) -> tuple[IntpArray, IntpArray]:
    """Source rows and columns of a nearest resize (half-pixel centres), cached per shape pair."""
    return _nearest_index(height_in, height), _nearest_index(width_in, width)


@lru_cache(maxsize=16)
def bilinear_taps(
    height_in: int, width_in: int, height: int, width: int
) -> tuple[IntpArray, IntpArray, F32, IntpArray, IntpArray, F32]:
    """``resize._linear_taps`` for rows then columns, cached per shape pair."""
    r0, r1, wr = _linear_taps(height_in, height)
    c0, c1, wc = _linear_taps(width_in, width)
    return r0, r1, wr, c0, c1, wc


def fill_input(
    out: F32,
    rgb: npt.NDArray[np.uint8] | None,
    depth: npt.NDArray[np.float32] | npt.NDArray[np.uint16],
    prev: npt.NDArray[np.float32] | npt.NDArray[np.uint16] | None,
    unit_m: float,
    depth_clip_m: float,
    depth_norm_m: float,
) -> None:
    """Fill ``out`` (1, 4 or 5, h, w) float32, zeroed by the caller, from one frame.

    ``rgb`` uint8 (H', W', 3) or None (channels left 0); ``depth`` and ``prev`` (H, W) of one dtype,
    metres when float32, units of ``unit_m`` metres when uint16, 0 = no measurement; ``prev`` None
    (or a 4-channel ``out``) leaves the temporal channel as it is.
    """
    h, w = out.shape[2], out.shape[3]
    rows, cols = nearest_taps(depth.shape[0], depth.shape[1], h, w)
    use_prev = prev is not None and out.shape[1] == 5
    _fill_depth(
        np.ascontiguousarray(depth),
        np.ascontiguousarray(prev) if use_prev and prev is not None else np.ascontiguousarray(depth),
        use_prev,
        np.float32(unit_m),
        np.float32(depth_clip_m),
        np.float32(depth_norm_m),
        rows,
        cols,
        out,
    )
    if rgb is not None:
        r0, r1, wr, c0, c1, wc = bilinear_taps(rgb.shape[0], rgb.shape[1], h, w)
        _fill_rgb(np.ascontiguousarray(rgb), r0, r1, wr, c0, c1, wc, out)


@numba.njit(cache=True, nogil=True)
def _fill_depth(
    depth: npt.NDArray[Any],  # float32 or uint16
    prev: npt.NDArray[Any],
    use_prev: bool,
    unit_m: np.float32,
    clip_m: np.float32,
    norm_m: np.float32,
    rows: IntpArray,
    cols: IntpArray,
    out: F32,
) -> None:  # pragma: no cover - compiled
    # float32 input: unit_m is 1.0 and x * 1.0 == x, so both dtypes run the numpy recipe's operations
    zero = np.float32(0.0)
    for i in range(out.shape[2]):
        ri = rows[i]
        for j in range(out.shape[3]):
            cj = cols[j]
            d = min(np.float32(depth[ri, cj]) * unit_m, clip_m)
            out[0, 3, i, j] = d / norm_m
            if use_prev:
                p = min(np.float32(prev[ri, cj]) * unit_m, clip_m)
                diff = abs(d - p) if (d > zero) and (p > zero) else zero
                out[0, 4, i, j] = diff / norm_m


@numba.njit(cache=True, nogil=True)
def _fill_rgb(
    rgb: npt.NDArray[np.uint8],
    r0: IntpArray,
    r1: IntpArray,
    wr: F32,
    c0: IntpArray,
    c1: IntpArray,
    wc: F32,
    out: F32,
) -> None:  # pragma: no cover - compiled
    # resize._bilinear's row blend then column blend, then the numpy recipe's * (1 / 255)
    inv = np.float32(1.0 / 255.0)
    for i in range(out.shape[2]):
        top = rgb[r0[i]]
        bot = rgb[r1[i]]
        w_r = wr[i]
        for j in range(out.shape[3]):
            w_c = wc[j]
            for k in range(3):
                tl = np.float32(top[c0[j], k])
                bl = np.float32(bot[c0[j], k])
                tr = np.float32(top[c1[j], k])
                br = np.float32(bot[c1[j], k])
                left = tl + (bl - tl) * w_r
                right = tr + (br - tr) * w_r
                out[0, k, i, j] = (left + (right - left) * w_c) * inv


def upsample_quantised(small: F32, height: int, width: int, bits: int = 8) -> npt.NDArray[np.generic]:
    """``ReliabilityMap.quantise(postprocess(small, height, width))``'s array in one pass, value for value.

    ``small`` float32 (h, w) network output; returns (height, width) uint8 (bits 8) or uint16 (16).
    """
    if small.ndim != 2 or height <= 0 or width <= 0:
        raise ValueError(f"cannot upsample an array of shape {small.shape} to {height}x{width}")
    if bits not in (8, 16):
        raise ValueError(f"bits must be 8 or 16, got {bits}")
    r0, r1, wr, c0, c1, wc = bilinear_taps(small.shape[0], small.shape[1], height, width)
    out = np.empty((height, width), dtype=np.uint8 if bits == 8 else np.uint16)
    src = np.ascontiguousarray(small, dtype=np.float32)
    top = np.float32(255.0 if bits == 8 else 65535.0)
    # same size: resize_bilinear returns its input as is, so no blend (a NaN must not reach neighbours)
    _upsample_quantised(src, small.shape == (height, width), r0, r1, wr, c0, c1, wc, top, out)
    return out


@numba.njit(cache=True, nogil=True)
def _upsample_quantised(
    small: F32,
    identity: bool,
    r0: IntpArray,
    r1: IntpArray,
    wr: F32,
    c0: IntpArray,
    c1: IntpArray,
    wc: F32,
    top: np.float32,
    out: npt.NDArray[np.uint8] | npt.NDArray[np.uint16],
) -> None:  # pragma: no cover - compiled
    # resize._bilinear, estimator.postprocess's clip to [0, 1], then ReliabilityMap.quantise: * top,
    # + 0.5 (round half up), clip to [0, top + 0.5], NaN -> 0, truncate
    zero = np.float32(0.0)
    one = np.float32(1.0)
    half = np.float32(0.5)
    # the row blend of each source column once per output row, then the column blend per pixel: the
    # same float32 operations as resize._bilinear (left/right are the row blends at c0/c1)
    blend = np.empty(small.shape[1], np.float32)
    for i in range(out.shape[0]):
        if identity:
            blend[:] = small[i]
        else:
            a = small[r0[i]]
            b = small[r1[i]]
            w_r = wr[i]
            for c in range(small.shape[1]):
                blend[c] = a[c] + (b[c] - a[c]) * w_r
        for j in range(out.shape[1]):
            if identity:
                v = blend[j]
            else:
                left = blend[c0[j]]
                right = blend[c1[j]]
                v = left + (right - left) * wc[j]
            if v != v:
                out[i, j] = 0
                continue
            v = min(max(v, zero), one)
            s = min(max(v * top + half, zero), top + half)
            out[i, j] = s
