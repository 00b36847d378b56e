"""Specular glare on polished floors: holes inside highlights, mirror depth around them.

Where the reflection of a ceiling LED or a window appears in the floor, the IR imagers see a bright,
featureless spot (no pattern to match: a hole) and, around it, the mirror image of the light and the
ceiling. The matcher then locks onto the *virtual* image below the floor: the measured depth is the
length of the reflected path, too long, so the 3-D point falls below the floor. Both follow the
highlight, which follows the viewpoint. The specular radiance is modulated by a smooth, slowly
drifting image-space field ``lf`` (polish and dirt vary) so that hole shapes are irregular.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True, fastmath=True, inline="always")
def specular_effect(spec: float, lf: float, t_hole: float, t_mirror: float) -> int:
    """0 = none, 1 = hole (saturated highlight), 2 = mirror depth (reflected image matched)."""
    s = spec * (0.4 + 1.2 * lf)
    if s > t_hole:
        return 1
    if s > t_mirror:
        return 2
    return 0
