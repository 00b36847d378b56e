"""Reliability targets from measured depth D and reference depth D*.

Soft target (Eq. 1): R* = exp(-|D - D*| / sigma(D*)) where D is valid, 0 where D is a hole. Where D is
valid but no reference exists (D* = 0: no view agreed on the geometry) the pixel carries no label and
gets loss weight 0. Holes are always labelled 0 with weight 1: a hole is never reliable evidence.
Binary target (ablation): 1 where |D - D*| <= k * sigma(D*), else 0, same weights.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from glareguard.errors import InputError
from glareguard.reference.sigma import SigmaModel

F32 = npt.NDArray[np.float32]


def check_depth(depth_m: npt.NDArray[np.floating], name: str = "depth_m") -> None:
    """Raise ``InputError`` unless ``depth_m`` is a finite, non-negative 2-D array."""
    if depth_m.ndim != 2:
        raise InputError(f"{name} must have shape (H, W), got {depth_m.shape}")
    if not np.issubdtype(depth_m.dtype, np.floating):
        raise InputError(f"{name} must be float metres, got dtype {depth_m.dtype}")
    if not np.all(np.isfinite(depth_m)):
        raise InputError(f"{name} contains NaN or inf")
    if np.any(depth_m < 0):
        raise InputError(f"{name} contains negative depth")


def _check_pair(depth_m: F32, reference_m: F32) -> None:
    check_depth(depth_m, "depth_m")
    check_depth(reference_m, "reference_m")
    if depth_m.shape != reference_m.shape:
        raise InputError(f"depth {depth_m.shape} and reference {reference_m.shape} differ in shape")


def target_weight(depth_m: F32, reference_m: F32) -> F32:
    """Loss weight per pixel: 1 where labelled (hole, or valid with a reference), 0 elsewhere."""
    _check_pair(depth_m, reference_m)
    labelled = (depth_m <= 0) | (reference_m > 0)
    return labelled.astype(np.float32)


def soft_target(depth_m: F32, reference_m: F32, sigma: SigmaModel | None = None) -> F32:
    """Eq. 1: exp(-|D - D*| / sigma(D*)) for valid D with a reference; 0 for holes and unlabelled pixels."""
    _check_pair(depth_m, reference_m)
    sig = (sigma or SigmaModel())(reference_m)
    both = (depth_m > 0) & (reference_m > 0)
    err = np.abs(depth_m - reference_m)
    ratio = np.divide(err, sig, out=np.full_like(err, np.inf), where=both & (sig > 0))
    out = np.where(both, np.exp(-ratio), 0.0)
    return out.astype(np.float32)


def binary_target(depth_m: F32, reference_m: F32, sigma: SigmaModel | None = None, k: float = 3.0) -> F32:
    """Ablation target: 1 where valid D lies within ``k`` sigma(D*) of the reference, else 0."""
    _check_pair(depth_m, reference_m)
    sig = (sigma or SigmaModel())(reference_m)
    both = (depth_m > 0) & (reference_m > 0)
    ok: npt.NDArray[np.bool_] = both & (np.abs(depth_m - reference_m) <= k * sig)
    return ok.astype(np.float32)
