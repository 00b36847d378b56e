"""Named variants of the RGF rule, benchmarked beside the paper's Eq. 3-4 (which stays the default).

``rate`` -- reliability as the update *rate*, not the target. The paper's Eq. 3,
p <- lambda p + (1 - lambda) R obs, drives a cell seen only with reliability R towards p = R, so an
obstacle seen with R < T_on (0.7) is never marked however often it is seen (design.md section 3). The
variant keeps the gate (R < tau_R neither marks nor clears) and the clearing step unchanged, and moves a
marked cell towards obs = 1 at a speed scaled by the cell's mean reliability:

    marked cell:   p <- p + (1 - lambda) * Rbar * (1 - p)      (Rbar = mean R of the cell's endpoints)
    cleared cell:  p <- lambda p                               (as in the paper)

so confident evidence converges as fast as the paper's rule with R = 1, and uncertain evidence takes
longer but is no longer capped. The variant runs the engine's own kernel (same projection, binning,
rays and marking-wins rule) on a scratch copy of the map, reads Rbar back from that paper update
(E = (p' - lambda p) / (1 - lambda)), and applies its own update and the hysteresis.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from glareguard.camera import Intrinsics
from glareguard.errors import InputError
from services.fusion.engine import Backend, CostmapEngine
from services.fusion.hysteresis import apply_hysteresis
from services.fusion.rgf import FrameCounts
from services.fusion.settings import FusionSettings

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]

VARIANTS: tuple[str, ...] = ("rate",)

_SENTINEL = -2


def rate_update(p: F32, p_paper: F32, observed: npt.NDArray[np.bool_], lambda_: float) -> F32:
    """The ``rate`` rule from the paper's update of the same frame.

    ``p`` float32 (rows, cols) before the frame, ``p_paper`` after the paper's weighted update, both in
    [0, 1]; ``observed`` bool cells with evidence. Returns the new p (float32, same shape).
    """
    p64 = p.astype(np.float64)
    e = (p_paper.astype(np.float64) - lambda_ * p64) / (1.0 - lambda_)
    e = np.clip(e, 0.0, 1.0)
    marked = observed & (e > 1e-5)
    out = p.copy()
    out[observed] = p_paper[observed]
    new_marked = p64 + (1.0 - lambda_) * e * (1.0 - p64)
    out[marked] = new_marked[marked].astype(np.float32)
    return out


class VariantEngine(CostmapEngine):
    """``CostmapEngine`` for method ``drm_rgf`` with the evidence rule of one of ``VARIANTS``."""

    def __init__(
        self,
        settings: FusionSettings,
        intrinsics: Intrinsics,
        variant: str = "rate",
        backend: Backend = "numba",
    ) -> None:
        if variant not in VARIANTS:
            raise InputError(f"unknown RGF variant {variant!r}; choose one of {', '.join(VARIANTS)}")
        if settings.rgf.mode != "weighted_gate":
            raise InputError(
                f"variant {variant!r} builds on rgf.mode 'weighted_gate', got {settings.rgf.mode!r}"
            )
        super().__init__(settings, intrinsics, "drm_rgf", backend)
        self.variant = variant

    def _rgf_update(self, depth: F32, rel: F32, pose: F64) -> FrameCounts:
        real_p, real_state = self._p, self._state
        scratch_p = real_p.copy()
        scratch_state = np.full(real_state.shape, _SENTINEL, np.int8)
        self._p, self._state = scratch_p, scratch_state
        try:
            counts = super()._rgf_update(depth, rel, pose)
        finally:
            self._p, self._state = real_p, real_state
        observed = scratch_state != _SENTINEL
        real_p[...] = rate_update(real_p, scratch_p, observed, self.settings.rgf.lambda_)
        h = self.settings.hysteresis
        apply_hysteresis(real_p, real_state, observed, h.t_on, h.t_off)
        return counts
