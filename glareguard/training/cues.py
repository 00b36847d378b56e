"""Local image cues as reliability scores: do they find the pixels that are wrong while valid?

The pure core of ``glareguard model cues`` (numpy in, scores out). Issue 16 asks whether local statistics
(depth std, hole density, colour saturation, distance to an edge or hole) belong in DRM-Net's input.
The measurement that decides it: each cue on its own, as a score where higher = more likely wrong,
ranked against the same wrong-while-valid label ``glareguard model eval-real`` uses
(``glareguard.metrics.wrong_while_valid``). A cue whose AUPRC stays near the base rate adds nothing a
network could not already compute from the depth it is given; one that beats R is worth an input.

Every cue is a function of one frame (depth in metres, 0 = hole; RGB uint8) and returns float64 (H, W).
Windows are square, centred, reflected at the image border (``scipy.ndimage`` default).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from glareguard.errors import InputError
from glareguard.training.real_metrics import local_std

F64 = npt.NDArray[np.float64]
Depth = npt.NDArray[np.float32]
Rgb = npt.NDArray[np.uint8]
SATURATED = 250  # a colour channel at or above this is clipped (specular highlight, sunlit glare)


def _holes(depth: Depth) -> npt.NDArray[np.bool_]:
    return ~(depth > 0)


def hole_density(size: int) -> Callable[[Depth, Rgb], F64]:
    """Share of holes in the size x size window."""

    def cue(depth: Depth, rgb: Rgb) -> F64:
        out: F64 = ndimage.uniform_filter(_holes(depth).astype(np.float64), size)
        return out

    return cue


def depth_std(size: int) -> Callable[[Depth, Rgb], F64]:
    """Sample std (m) of the valid depths in the window (the heuristic's statistic at another size)."""

    def cue(depth: Depth, rgb: Rgb) -> F64:
        return local_std(depth, size).astype(np.float64)

    return cue


def depth_off_local_mean(size: int) -> Callable[[Depth, Rgb], F64]:
    """|D - mean of the valid depths in the window| (m): a pixel off its neighbourhood."""

    def cue(depth: Depth, rgb: Rgb) -> F64:
        d = np.where(depth > 0, depth, 0.0).astype(np.float64)
        valid = (depth > 0).astype(np.float64)
        n = ndimage.uniform_filter(valid, size)
        mean = ndimage.uniform_filter(d, size) / np.maximum(n, 1e-12)
        out: F64 = np.where(depth > 0, np.abs(d - mean), 0.0)
        return out

    return cue


def hole_nearness(depth: Depth, rgb: Rgb) -> F64:
    """1 / (1 + distance in pixels to the nearest hole); 0 in a frame without holes."""
    holes = _holes(depth)
    if not holes.any():
        return np.zeros(depth.shape, np.float64)
    dist = ndimage.distance_transform_edt(~holes)
    out: F64 = 1.0 / (1.0 + np.asarray(dist, np.float64))
    return out


def saturation_density(size: int) -> Callable[[Depth, Rgb], F64]:
    """Share of pixels in the window with a clipped colour channel (>= SATURATED)."""

    def cue(depth: Depth, rgb: Rgb) -> F64:
        sat = (rgb >= SATURATED).any(axis=2).astype(np.float64)
        out: F64 = ndimage.uniform_filter(sat, size)
        return out

    return cue


def colour_std(size: int) -> Callable[[Depth, Rgb], F64]:
    """Std of the grey level in the window, inverted (-std): glass and glossy surfaces are smooth."""

    def cue(depth: Depth, rgb: Rgb) -> F64:
        g = rgb.astype(np.float64).mean(axis=2)
        m1 = ndimage.uniform_filter(g, size)
        m2 = ndimage.uniform_filter(g * g, size)
        out: F64 = -np.sqrt(np.maximum(m2 - m1 * m1, 0.0))
        return out

    return cue


def depth_edge_nearness(depth: Depth, rgb: Rgb) -> F64:
    """1 / (1 + distance to the nearest depth edge: a valid neighbour more than 5 cm away)."""
    d = np.where(depth > 0, depth, np.nan).astype(np.float64)
    edge = np.zeros(depth.shape, bool)
    down = np.abs(np.diff(d, axis=0)) > 0.05  # NaN (a hole) compares False: holes are not edges
    right = np.abs(np.diff(d, axis=1)) > 0.05
    edge[:-1] |= down
    edge[1:] |= down
    edge[:, :-1] |= right
    edge[:, 1:] |= right
    if not edge.any():
        return np.zeros(depth.shape, np.float64)
    out: F64 = 1.0 / (1.0 + np.asarray(ndimage.distance_transform_edt(~edge), np.float64))
    return out


CUES: dict[str, tuple[Callable[[Depth, Rgb], F64], str]] = {
    "hole_density_5": (hole_density(5), "share of holes in the 5x5 window"),
    "hole_density_21": (hole_density(21), "share of holes in the 21x21 window"),
    "hole_density_81": (hole_density(81), "share of holes in the 81x81 window"),
    "hole_nearness": (hole_nearness, "1 / (1 + pixels to the nearest hole)"),
    "depth_std_5": (depth_std(5), "std of the valid depths, 5x5 (the heuristic's statistic)"),
    "depth_std_21": (depth_std(21), "std of the valid depths, 21x21"),
    "depth_off_mean_21": (depth_off_local_mean(21), "|D - mean of the valid depths in 21x21|"),
    "depth_edge_nearness": (depth_edge_nearness, "1 / (1 + pixels to a > 5 cm depth step)"),
    "saturation_21": (saturation_density(21), "share of clipped colour pixels (>= 250) in 21x21"),
    "colour_smoothness_11": (colour_std(11), "- std of the grey level in 11x11"),
}


def cue_scores(depth_m: Depth, rgb: Rgb) -> dict[str, F64]:
    """Every cue of ``CUES`` for one frame: ``depth_m`` float32 (H, W) metres (0 = hole), ``rgb`` uint8
    (H, W, 3). Higher = more likely wrong. Bad shapes or dtypes raise ``InputError``."""
    if not isinstance(depth_m, np.ndarray) or depth_m.ndim != 2 or depth_m.dtype != np.float32:
        raise InputError("cues: depth_m must be a float32 (H, W) array of metres")
    if not isinstance(rgb, np.ndarray) or rgb.dtype != np.uint8 or rgb.shape != (*depth_m.shape, 3):
        raise InputError(f"cues: rgb must be uint8 {(*depth_m.shape, 3)}, got {getattr(rgb, 'shape', None)}")
    d = np.where(np.isfinite(depth_m), depth_m, np.float32(0.0)).astype(np.float32)
    return {name: fn(d, rgb) for name, (fn, _) in CUES.items()}
