"""Spatial median baseline: a k x k median of depth that ignores holes, then validity gating.

Output pixel = median of the non-zero depths in its k x k window (k = 5), provided at least
``min_valid_fraction`` of the window (default half: 13 of 25; of the in-image part of the window at
the border) holds a measurement; otherwise 0 (hole).
Ignoring zeros keeps hole borders from being eroded towards 0; the majority rule keeps the filter from
inventing depth inside large holes (a plain median with zeros counted would return 0 there as well).
Even counts take the mean of the two middle values.
"""

from __future__ import annotations

# numba caches this module's kernels in __pycache__ keyed by file name and source stamp; its payload
# names the module's import path, so the module moving to glareguard.services changed this file too
# (a cache written under the old path would not load).
import math

import numba
import numpy as np
import numpy.typing as npt

F32 = npt.NDArray[np.float32]


@numba.njit(cache=True, nogil=True, inline="always")
def _ranked(buf: F32, n: int, k_lo: int, k_hi: int) -> tuple[float, float]:
    """Values of rank k_lo and k_hi (0-based) in buf[0:n] by rank counting.

    buf[i] has rank k when (# values < buf[i]) <= k < (# values <= buf[i]). The inner count is
    branch-free and vectorises; for at most 25 values this beats sorting and quickselect (their
    data-dependent branches mispredict on noisy depth).
    """
    lo = np.nan
    hi = np.nan
    found_lo = False
    found_hi = False
    for i in range(n):
        x = buf[i]
        less = 0
        leq = 0
        for j in range(n):
            y = buf[j]
            less += y < x
            leq += y <= x
        if not found_lo and less <= k_lo < leq:
            lo = np.float64(x)
            found_lo = True
        if not found_hi and less <= k_hi < leq:
            hi = np.float64(x)
            found_hi = True
        if found_lo and found_hi:
            break
    return lo, hi


@numba.njit(cache=True, nogil=True)
def _median_kernel(depth: F32, k: int, min_valid_fraction: float, out: F32) -> None:
    h, w = depth.shape
    rad = k // 2
    buf = np.empty(k * k, np.float32)
    for v in range(h):
        v0 = max(v - rad, 0)
        v1 = min(v + rad + 1, h)
        for u in range(w):
            u0 = max(u - rad, 0)
            u1 = min(u + rad + 1, w)
            min_valid = max(1, math.ceil(min_valid_fraction * (v1 - v0) * (u1 - u0) - 1e-9))
            n = 0
            for vv in range(v0, v1):
                for uu in range(u0, u1):
                    d = depth[vv, uu]
                    if d > 0.0:
                        buf[n] = d
                        n += 1
            if n < min_valid:
                out[v, u] = 0.0
            elif n % 2 == 1:
                mid, _ = _ranked(buf, n, n // 2, n // 2)
                out[v, u] = np.float32(mid)
            else:
                lower, upper = _ranked(buf, n, n // 2 - 1, n // 2)
                out[v, u] = np.float32(0.5 * (lower + upper))


def median_filter_depth(depth_m: F32, kernel: int = 5, min_valid_fraction: float = 0.5) -> F32:
    """float32 (H, W) hole-aware median of ``depth_m`` (float32 (H, W), 0 = hole)."""
    if kernel < 1 or kernel % 2 == 0:
        raise ValueError("kernel must be a positive odd number")
    out = np.empty_like(depth_m, dtype=np.float32)
    _median_kernel(np.ascontiguousarray(depth_m, np.float32), kernel, min_valid_fraction, out)
    return out
