"""Sunlight: IR saturation holes and speckle.

Sunlight carries far more near-IR than the projector: where it falls directly on a surface the IR
imagers saturate and the pattern disappears (holes covering the core of a sun patch, with a ragged
boundary from a smooth field ``lf``). Around the core, the pattern's contrast is low: matching is
noisy (``sun_sigma`` times the base disparity noise) and isolated pixels drop out (speckle).
"""

from __future__ import annotations

from numba import njit


@njit(cache=True, fastmath=True, inline="always")
def sun_effect(sun: float, lf: float, t_hole: float, p_speckle: float, h: float) -> int:
    """0 = not sunlit, 1 = saturation hole, 2 = speckle hole, 3 = sunlit (noisier matching)."""
    if sun <= 0.0:
        return 0
    s = sun * (0.4 + 1.2 * lf)
    if s > t_hole:
        return 1
    if h < p_speckle * min(s / t_hole, 1.0) * 2.0:
        return 2
    return 3
