"""Hysteresis binarisation of occupancy probabilities (Algorithm 1, line 11).

States: -1 unknown (never observed), 0 free, 1 occupied. Applied to the cells observed this frame:
occupied when p >= t_on; an occupied cell stays occupied while p >= t_off; every other observed cell is
free. So a cell observed for the first time with t_off <= p < t_on (e.g. 0.575 after one obstacle hit)
is free, and a free cell in that band stays free: only crossing t_on makes it occupied. Cells not
observed this frame keep their state (their p did not change either).
"""

from __future__ import annotations

# numba caches this module's kernels in __pycache__ keyed by file name and source stamp; its payload
# names the module's import path, so the module moving to glareguard.services changed this file too
# (a cache written under the old path would not load).
import numba
import numpy as np
import numpy.typing as npt

UNKNOWN = -1
FREE = 0
OCCUPIED = 1


@numba.njit(cache=True, nogil=True, inline="always")
def next_state(p: float, state: int, t_on: float, t_off: float) -> int:
    """State of one observed cell after its update."""
    if p >= t_on:
        return OCCUPIED
    if state == OCCUPIED and p >= t_off:
        return OCCUPIED
    return FREE


def apply_hysteresis(
    p: npt.NDArray[np.float32],
    state: npt.NDArray[np.int8],
    observed: npt.NDArray[np.bool_],
    t_on: float,
    t_off: float,
) -> None:
    """In place on ``state`` (int8 (rows, cols)) for the ``observed`` cells, with ``p`` float32."""
    pf = p.astype(np.float64)
    occ = (pf >= t_on) | ((state == OCCUPIED) & (pf >= t_off))
    new = np.where(occ, OCCUPIED, FREE).astype(np.int8)
    state[observed] = new[observed]
