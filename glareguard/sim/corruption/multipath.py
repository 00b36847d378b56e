"""Spikes of both signs from multipath and mismatched correspondences.

IR light that bounces floor -> wall -> camera, or a repetitive texture that the matcher pairs with the
wrong dot, shifts the disparity of a whole region by a roughly constant offset (``blobs.py`` carries
one log-normal offset per blob, sign positive with probability ``p_positive``). A positive offset makes
depth too SHORT: a floor pixel shortened below ~2/3 of its range lifts its 3-D point into the obstacle
height band [0.1, 2.0] m for a camera 0.3 m high, which is how phantom obstacles form. A negative
offset makes it too long and pushes the point below the floor (or out of range: a hole).
Mismatches are more frequent and larger on glossy floors (``glossy_gain`` on too-short offsets).
"""

from __future__ import annotations

from numba import njit

from glareguard.camera import D435_848x480
from glareguard.sim.corruption.noise import BASELINE_M

# f b of the native 848 x 480 stream: offsets are specified at that scale.
FB_NATIVE_PX_M = float(D435_848x480.fx * BASELINE_M)


@njit(cache=True, fastmath=True, inline="always")
def spike_offset(
    blob_value: float,
    glossy: float,
    within: float,
    disparity_px: float,
    exponent: float,
    glossy_gain: float,
    fb_px_m: float = FB_NATIVE_PX_M,
    max_offset_px: float = 1e9,
) -> float:
    """Disparity offset (px) of a pixel inside a spike blob; ``within`` in [0, 1] adds a gentle ramp.

    The offset scales as ``(d / 10 px) ** exponent``: 0 is a constant disparity error (depth error
    growing with z^2, wrong-dot matches), 1 a constant *relative* depth error (a matching window
    biased by a fraction of the disparity, as on slanted or partly specular patches). Disparities and
    offsets are measured at the native 848 x 480 scale, so a stream at another resolution (``fb_px_m``
    = its f b) has the same depth errors. On glossy floors the matcher also pairs dots with the mirror
    images of nearer objects, so *positive* offsets (too short) are amplified by ``glossy_gain`` there:
    the source of phantom obstacles.

    ``max_offset_px`` (native px) bounds |offset|: a wrong-dot match pairs a dot with a nearby one, not
    an arbitrary one. Without the bound the log-normal tail of the blob values lifted near floor
    pixels into the obstacle band: floor at z needs an offset >= 0.5 f b / z to rise above 0.1 m
    (camera 0.3 m up), so a bound of 8 px keeps every floor phantom beyond z / 1.5 >= 0.87 m."""
    gain = glossy_gain if (glossy > 0.5 and blob_value > 0.0) else 1.0
    s = fb_px_m / FB_NATIVE_PX_M
    d_native = disparity_px / s
    scale = (d_native / 10.0) ** exponent if exponent != 0.0 else 1.0
    off = blob_value * gain * (0.8 + 0.4 * within) * scale
    return min(max(off, -max_offset_px), max_offset_px) * s
