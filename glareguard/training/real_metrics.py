"""Scores of a reliability map on real frames with a reference depth: the pure core of
``glareguard model eval-real`` (numpy in, numbers out; no files, no model).

Per frame and pooled over frames (definitions in ``glareguard.metrics.DEFINITIONS``):

- AUPRC of 1 - R for wrong-while-valid pixels (valid raw and reference depth, |D - D_ref| > 2 cm),
  and of the heuristic on the same pixels: R_h = exp(-(5x5 local depth std) / 1 cm);
- ECE of R (and of R_h) as P(depth within 2 cm of D_ref) over pixels with reference depth, a hole
  counting as not within tolerance, with the reliability diagram;
- missing / correct / wrong pixel counts at the distance-scaled tolerance max(1 cm, 2 % D_ref);
- mean R on holes, on wrong-while-valid and on within-tolerance pixels (where the model's R sits).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from glareguard import metrics
from glareguard.errors import InputError

F32 = npt.NDArray[np.float32]
HEURISTIC_SIZE = 5
HEURISTIC_SCALE_M = 0.01
HEURISTIC = "R_h = exp(-(sample std of the valid raw depths in the 5x5 window) / 0.01 m); 1 with < 2 valid"


def local_std(depth_m: npt.NDArray[np.floating], size: int = HEURISTIC_SIZE) -> F32:
    """Sample standard deviation of valid depth (> 0) in a size x size window; 0 with < 2 valid.

    Outside the image the window is padded by reflection (``scipy.ndimage`` default).
    """
    d = np.asarray(depth_m, dtype=np.float64)
    if d.ndim != 2:
        raise InputError(f"depth_m must be 2-D (H, W), got shape {d.shape}")
    if size < 1:
        raise InputError(f"size must be >= 1, got {size}")
    valid = (d > 0).astype(np.float64)
    d = np.where(valid > 0, d, 0.0)  # NaN and negative depth are holes, as the loader treats them
    area = size * size
    n = np.rint(ndimage.uniform_filter(valid, size) * area)
    s1 = ndimage.uniform_filter(d, size) * area
    s2 = ndimage.uniform_filter(d * d, size) * area
    var = np.where(n >= 2, (s2 - s1 * s1 / np.maximum(n, 1)) / np.maximum(n - 1, 1), 0.0)
    out: F32 = np.sqrt(np.maximum(var, 0.0)).astype(np.float32)
    return out


def heuristic_reliability(depth_m: npt.NDArray[np.floating]) -> F32:
    """The 5x5 filter baseline every learned R must beat: exp(-local std / 1 cm)."""
    out: F32 = np.exp(-local_std(depth_m) / np.float32(HEURISTIC_SCALE_M)).astype(np.float32)
    return out


@dataclass(frozen=True)
class FramePixels:
    """The flat per-pixel arrays of one frame that the scores pool over frames."""

    wrong: npt.NDArray[np.bool_]  # over valid pixels: |D - D_ref| > 2 cm
    score_model: npt.NDArray[np.float64]  # 1 - R over valid pixels
    score_heuristic: npt.NDArray[np.float64]  # 1 - R_h over valid pixels
    score_mask: npt.NDArray[np.float64] | None  # transparent-object mask over valid pixels
    within: npt.NDArray[np.bool_]  # over pixels with reference: depth within 2 cm
    is_hole: npt.NDArray[np.bool_]  # over pixels with reference
    r: npt.NDArray[np.float64]  # R over pixels with reference
    r_heuristic: npt.NDArray[np.float64]  # R_h over pixels with reference
    counts: metrics.PixelCounts


def frame_pixels(
    depth_m: npt.NDArray[np.floating],
    ref_m: npt.NDArray[np.floating],
    reliability: npt.NDArray[np.floating],
    mask: npt.NDArray[np.bool_] | None = None,
) -> FramePixels:
    """Label and score one frame. ``depth_m``, ``ref_m`` (metres, 0 = none) and ``reliability``
    (R in [0, 1]) are (H, W) of one shape; ``mask`` (bool, optional) marks transparent objects."""
    d = np.asarray(depth_m)
    ref = np.asarray(ref_m)
    r = np.asarray(reliability)
    if d.ndim != 2:
        raise InputError(f"depth_m must be 2-D (H, W), got shape {d.shape}")
    for name, arr in (("ref_m", ref), ("reliability", r)):
        if arr.shape != d.shape:
            raise InputError(f"{name} must have the shape of depth_m {d.shape}, got {arr.shape}")
        if not np.issubdtype(arr.dtype, np.floating):
            raise InputError(f"{name} must be a float array, got {arr.dtype}")
    if not np.issubdtype(d.dtype, np.floating):
        raise InputError(f"depth_m must be a float array (metres), got {d.dtype}")
    if not np.all(np.isfinite(r)) or np.any(r < 0) or np.any(r > 1):
        raise InputError("reliability must be finite and in [0, 1]")
    if mask is not None and (mask.shape != d.shape or mask.dtype != np.bool_):
        raise InputError(f"mask must be bool of shape {d.shape}, got {mask.dtype} {mask.shape}")
    # NaN/inf raw depth is a hole (as the reliability service reads it); the reference is trusted.
    d = np.where(np.isfinite(d), d, 0.0)
    wrong, valid = metrics.wrong_while_valid(d, ref)
    within, has_ref = metrics.within_tolerance(d, ref)
    r_h = heuristic_reliability(d).astype(np.float64)
    r64 = r.astype(np.float64)
    return FramePixels(
        wrong=wrong[valid],
        score_model=1.0 - r64[valid],
        score_heuristic=1.0 - r_h[valid],
        score_mask=None if mask is None else mask[valid].astype(np.float64),
        within=within[has_ref],
        is_hole=(has_ref & ~valid)[has_ref],
        r=r64[has_ref],
        r_heuristic=r_h[has_ref],
        counts=metrics.pixel_counts(d, ref),
    )


def auprc_or_none(scores: npt.NDArray[np.float64], labels: npt.NDArray[np.bool_]) -> float | None:
    """AUPRC, or None (JSON null) when it is undefined: no pixel or no positive."""
    if labels.size == 0 or not labels.any():
        return None
    return metrics.auprc(scores, labels)


def _mean(values: npt.NDArray[np.float64]) -> float | None:
    return float(values.mean()) if values.size else None


def summarize(parts: list[FramePixels], with_diagram: bool = False) -> dict[str, Any]:
    """Scores pooled over ``parts`` (one frame, or all): every pixel weighs the same."""
    if not parts:
        raise InputError("no frames to score")
    cat = np.concatenate
    wrong = cat([p.wrong for p in parts])
    within = cat([p.within for p in parts])
    hole = cat([p.is_hole for p in parts])
    r = cat([p.r for p in parts])
    r_h = cat([p.r_heuristic for p in parts])
    counts = sum((p.counts for p in parts), metrics.PixelCounts(0, 0, 0))
    out: dict[str, Any] = {
        "pixels_with_reference": int(within.size),
        "pixels_valid": int(wrong.size),
        "wrong_while_valid": int(wrong.sum()),
        "base_rate": float(wrong.mean()) if wrong.size else None,
        "auprc_model": auprc_or_none(cat([p.score_model for p in parts]), wrong),
        "auprc_heuristic": auprc_or_none(cat([p.score_heuristic for p in parts]), wrong),
    }
    if all(p.score_mask is not None for p in parts):
        out["auprc_mask"] = auprc_or_none(
            cat([p.score_mask for p in parts if p.score_mask is not None]), wrong
        )
    cal_model = metrics.calibration(r, within) if r.size else None
    cal_heur = metrics.calibration(r_h, within) if r.size else None
    out["ece_model"] = None if cal_model is None else cal_model.ece
    out["ece_heuristic"] = None if cal_heur is None else cal_heur.ece
    valid = ~hole
    out["ece_model_valid_only"] = metrics.calibration(r[valid], within[valid]).ece if valid.any() else None
    out["counts"] = {"missing": counts.missing, "correct": counts.correct, "wrong": counts.wrong}
    out["mean_r"] = {
        "hole": _mean(r[hole]),
        "wrong_while_valid": _mean(r[valid & ~within]),
        "within_tolerance": _mean(r[within]),
    }
    if with_diagram and cal_model is not None and cal_heur is not None:
        out["reliability_diagram"] = {"model": cal_model.to_dict(), "heuristic": cal_heur.to_dict()}
    return out


def definitions() -> dict[str, str]:
    """The printable definitions behind ``summarize``'s keys."""
    d = metrics.DEFINITIONS
    return {
        "auprc": f"average precision of 1 - R for wrong-while-valid pixels: {d['wrong_while_valid']}",
        "heuristic": HEURISTIC,
        "ece": d["ECE"],
        "ece_model_valid_only": "the same ECE over valid raw depth only (holes left out)",
        "counts": d["pixel_counts"],
        "mean_r": "mean R over holes / valid pixels off by > 0.02 m / pixels within 0.02 m (reference pixels)",
    }
