"""Glass: the IR pattern passes through the pane, or is partly reflected by it.

Clean glass transmits the projected pattern: the matcher sees the wall *behind* the pane (see-through
depth: the true obstacle vanishes from the depth image, and the map gets free space where the glass
is). Grazing views and bright glints show a reflection instead: the matched depth is the length of the
reflected path (a mirror image behind the pane). Smudges, decals and frosting make the pane return its
own depth. Which of these applies is decided by a smooth image-space field (``lf``), so the regions are
coherent and drift with the viewpoint.

Behind curved glass (a bottle, ``gap``) the refracted pattern only matches where the surface behind is
close: see-through depth a few centimetres too far low on a bottle, holes where it looks far past it.

Where a pane has a dark or distant space behind it, its reflection outshines what lies behind and the
matcher locks onto the mirror image of the room in front of it (the reflected path to the first object
it meets), as long as that object is near enough for the projector's reflected dots to outshine the
scene behind (``reach``: the mirror image at most this much deeper than the pane, in z-depth). Those
patches are fixed on the pane (``pane``, a world-anchored field, below ``mirror``), so
their mirror images are the room's objects at fixed world positions behind the glass, seen alike from
every viewpoint: phantoms a multi-view check confirms instead of removing.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True, fastmath=True, inline="always")
def in_mirror_patch(z_pane: float, z_mirror: float, pane: float, mirror: float, reach: float) -> bool:
    """A pane pixel inside a mirror patch whose mirror image is within reach."""
    return pane < mirror and z_mirror - z_pane <= reach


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
    pane: float,
    mirror: float,
    reach: float,
    gap: float,
) -> float:
    """Depth the D435 reports for a pixel whose first surface is glass (0 = hole)."""
    glint = spec * (0.4 + 1.2 * lf2) > refl_t
    if z_mirror > 0.0 and (glint or in_mirror_patch(z_pane, z_mirror, pane, mirror, reach)):
        return z_mirror
    if lf < see:
        # Through a curved bottle the pattern is refracted on its way to the surface behind and back:
        # the farther that surface, the more the two views' dots disagree, until nothing matches.
        if z_behind - z_pane > gap * (0.6 + 0.8 * lf2):
            return 0.0
        return z_behind
    if lf < see + hole:
        return 0.0
    return z_pane
