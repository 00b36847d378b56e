"""Glass: the IR pattern passes through the pane, or is partly reflected by it.

Clean glass transmits the projected pattern: the matcher sees the wall *behind* the pane (see-through
depth: the true obstacle vanishes from the depth image, and the map gets free space where the glass
is). Grazing views and bright glints show a reflection instead: the matched depth is the length of the
reflected path (a mirror image behind the pane). Smudges, decals and frosting make the pane return its
own depth. Which of these applies is decided by a smooth image-space field (``lf``), so the regions are
coherent and drift with the viewpoint.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True, fastmath=True, inline="always")
def glass_return(
    z_pane: float,
    z_behind: float,
    z_mirror: float,
    spec: float,
    lf: float,
    lf2: float,
    see: float,
    hole: float,
    refl_t: float,
) -> float:
    """Depth the D435 reports for a pixel whose first surface is glass (0 = hole)."""
    if spec * (0.4 + 1.2 * lf2) > refl_t and z_mirror > 0.0:
        return z_mirror
    if lf < see:
        return z_behind
    if lf < see + hole:
        return 0.0
    return z_pane
