"""Free-space rays on the ground plane, in integer cell arithmetic.

A ray from cell (r0, c0) to cell (r1, c1) visits, for k = 0 .. n (n = max(|dr|, |dc|)), the cell
(r0 + round(dr k / n), c0 + round(dc k / n)) with round-half-up done in integers, i.e. a DDA between cell
centres. Integer arithmetic keeps the numba kernel and the numpy reference identical. ``include_end``
False stops short of the endpoint cell (k = 0 .. n - 1): the endpoint cell holds the obstacle or floor
hit itself. The start cell (the camera's) is always cleared when ``n > 0``.
"""

from __future__ import annotations

# numba caches this module's kernels in __pycache__ keyed by file name and source stamp; its payload
# names the module's import path, so the module moving to glareguard.services changed this file too
# (a cache written under the old path would not load).
import numba
import numpy as np
import numpy.typing as npt

I64 = npt.NDArray[np.int64]


@numba.njit(cache=True, nogil=True, inline="always")
def trace_ray(
    r0: int, c0: int, r1: int, c1: int, include_end: bool, out: npt.NDArray[np.uint8], bit: int
) -> None:
    """OR ``bit`` into ``out[r, c]`` for every in-window cell the ray visits."""
    rows, cols = out.shape
    dr = r1 - r0
    dc = c1 - c0
    n = max(abs(dr), abs(dc))
    last = n if include_end else n - 1
    if n == 0:
        if include_end and 0 <= r0 < rows and 0 <= c0 < cols:
            out[r0, c0] |= bit
        return
    two_n = 2 * n
    for k in range(last + 1):
        r = r0 + (2 * dr * k + n) // two_n
        c = c0 + (2 * dc * k + n) // two_n
        if 0 <= r < rows and 0 <= c < cols:
            out[r, c] |= bit


def ray_cells(r0: int, c0: int, r1: I64, c1: I64, include_end: npt.NDArray[np.bool_]) -> tuple[I64, I64]:
    """Vectorised ``trace_ray`` for many targets from one start: the visited (rows, cols), unclipped.

    ``r1``, ``c1`` int64 (M,) target cells, ``include_end`` bool (M,). Returns int64 arrays of all visited
    cells (with repeats), possibly outside the window; the caller clips.
    """
    dr = r1 - r0
    dc = c1 - c0
    n = np.maximum(np.abs(dr), np.abs(dc))
    count = np.where(include_end, n + 1, n)
    total = int(count.sum())
    if total == 0:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    ray = np.repeat(np.arange(n.size), count)
    starts = np.cumsum(count) - count
    k = np.arange(total, dtype=np.int64) - starts[ray]
    nn = n[ray]
    safe = np.maximum(nn, 1)
    rr = r0 + (2 * dr[ray] * k + nn) // (2 * safe)
    cc = c0 + (2 * dc[ray] * k + nn) // (2 * safe)
    return rr, cc
