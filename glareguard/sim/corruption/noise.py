"""D435 base noise: stereo matching error in disparity, and disparity quantisation.

Depth from stereo is ``z = f b / d``. A matching error of ``sigma_d`` px (the "subpixel" accuracy,
~0.08 px for the D435) becomes ``sigma_z = z^2 sigma_d / (f b)``: RMS error grows with the square of
range (baseline b = 50 mm, f in px). The disparity is then quantised to ``quant_px`` steps, which gives
the characteristic depth terracing at long range.
"""

from __future__ import annotations

from numba import njit

BASELINE_M = 0.050


@njit(cache=True, fastmath=True, inline="always")
def stereo_depth(
    z: float, fb: float, disp_offset_px: float, sigma_px: float, n01: float, quant_px: float
) -> float:
    """Measured depth for true depth ``z``: disparity + offset + N(0, sigma) noise, quantised; 0 if d <= 0."""
    d = fb / z + disp_offset_px + sigma_px * n01
    if quant_px > 0.0:
        d = quant_px * int(d / quant_px + 0.5)
    if d <= 1e-3:
        return 0.0
    return fb / d
