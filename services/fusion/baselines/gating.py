"""Validity/range gating baseline: every valid in-range pixel is trusted (R = 1), same EMA as RGF.

With R = 1 the RGF rule reduces to a plain occupancy EMA of accepted evidence: the gate (tau_R) always
passes and every weight is 1, so a cell seen as an obstacle converges to p = 1 and is marked after
ceil(log(0.3/0.5)/log(0.85)) = 4 consecutive hits from the prior.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt


class UnitReliability:
    """Cached all-ones reliability of one image shape (float32 (H, W))."""

    def __init__(self, shape: tuple[int, int]) -> None:
        self.ones: npt.NDArray[np.float32] = np.ones(shape, np.float32)

    def __call__(self) -> npt.NDArray[np.float32]:
        return self.ones
