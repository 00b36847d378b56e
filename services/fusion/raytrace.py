"""Free-space rays on the ground plane, in integer cell arithmetic.

A ray from cell (r0, c0) to cell (r1, c1) visits, for k = 0 .. n (n = max(|dr|, |dc|)), the cell
(r0 + round(dr k / n), c0 + round(dc k / n)) with round-half-up done in integers, i.e. a DDA between cell
centres. Integer arithmetic keeps the numba kernel and the numpy reference identical. ``include_end``
False stops short of the endpoint cell (k = 0 .. n - 1): the endpoint cell holds the obstacle or floor
hit itself. The start cell (the camera's) is always cleared when ``n > 0``.

With a ``stop`` layer (the map's hysteresis state, ``ranges.clear_through_occupied`` false) a ray ends
before the first in-window cell after the start that is occupied (state 1): it neither clears that cell
nor any cell behind it. The start cell is never a stop, so a robot the map puts inside an obstacle still
clears around itself.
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
    r0: int,
    c0: int,
    r1: int,
    c1: int,
    include_end: bool,
    out: npt.NDArray[np.uint8],
    bit: int,
    stop: npt.NDArray[np.int8],
    use_stop: bool,
) -> None:
    """OR ``bit`` into ``out[r, c]`` for every in-window cell the ray visits (up to a stop, with
    ``use_stop``: ``stop`` has ``out``'s shape)."""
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
            if use_stop and k > 0 and stop[r, c] == 1:
                return
            out[r, c] |= bit


def ray_cells(
    r0: int,
    c0: int,
    r1: I64,
    c1: I64,
    include_end: npt.NDArray[np.bool_],
    stop: npt.NDArray[np.int8] | None = None,
) -> tuple[I64, I64]:
    """Vectorised ``trace_ray`` for many targets from one start: the visited (rows, cols), unclipped.

    ``r1``, ``c1`` int64 (M,) target cells, ``include_end`` bool (M,), ``stop`` the int8 (rows, cols)
    state layer rays end at (None: none). Returns int64 arrays of all visited cells (with repeats),
    possibly outside the window; the caller clips.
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
    if stop is not None:
        rows, cols = stop.shape
        inside = (rr >= 0) & (rr < rows) & (cc >= 0) & (cc < cols)
        blocked = np.zeros(total, np.bool_)
        blocked[inside] = stop[rr[inside], cc[inside]] == 1
        blocked &= k > 0
        first = np.full(n.size, np.iinfo(np.int64).max, np.int64)
        np.minimum.at(first, ray[blocked], k[blocked])
        keep = k < first[ray]
        rr, cc = rr[keep], cc[keep]
    return rr, cc
