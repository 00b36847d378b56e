"""Holes where the projected IR pattern is lost.

- Occlusion edges: at a depth discontinuity the right imager cannot see what the left one sees, so a
  band left of a nearer surface carries no match (probability ``edge_p`` per pixel in the band).
- Weak returns: dark, IR-absorbing materials return little of the pattern; the loss grows with range
  (inverse-square fall-off of the projector).
- Grazing glossy surfaces: a polished floor mirrors the pattern away from the camera; below an
  incidence cosine ``graze_cos`` (modulated by a smooth image-space field, so the hole boundary is
  ragged and drifts) the floor returns no pattern.
- Blob holes: coherent image-space regions (``blobs.py``) where matching fails without a visible cause.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True, fastmath=True, inline="always")
def edge_hole(depth, v: int, u: int, z: float, p_edge: float, h: float) -> bool:  # type: ignore[no-untyped-def]
    """True for pixels in the occlusion band left of a nearer surface (3 px wide)."""
    width = depth.shape[1]
    for k in range(1, 4):
        if u + k < width:
            zn = depth[v, u + k]
            if zn > 0.0 and zn < z * 0.9:
                return h < p_edge
    return False


@njit(cache=True, fastmath=True, inline="always")
def weak_return_hole(z: float, ir_albedo: float, p_dark: float, p_far: float, lf: float, h: float) -> bool:
    """Dropout grows with (1 - IR albedo) and with range: the projected dots fade with distance, so
    beyond a few metres the matcher loses confidence over patches (``lf`` gives them coherent shapes)."""
    p = p_dark * (1.0 - ir_albedo) * (0.3 + (z / 4.0) ** 2)
    r = z / 10.0
    if p_far > 0.0 and lf < p_far * 10.0 * r * r * r * r * r * r:
        return True
    return h < p


@njit(cache=True, fastmath=True, inline="always")
def grazing_hole(cos_inc: float, glossy: float, graze_cos: float, lf: float) -> bool:
    """A glossy surface seen at grazing incidence mirrors the pattern away."""
    return glossy > 0.5 and cos_inc < graze_cos * (0.4 + 1.2 * lf)
