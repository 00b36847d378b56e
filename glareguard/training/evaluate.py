"""Evaluation of a shipped (ONNX) DRM-Net: held-out simulated sequences and the real D435 frames.

Torch-free: it runs the model through ``ReliabilityEstimator`` (ONNX Runtime), end to end at the
native depth resolution (preprocess, network, bilinear upsampling), as the services do.

- Simulated test sequences: AUPRC and F1 of 1 - R for corrupted pixels, the label coming from the
  recording's clean depth (``cache.corrupted_label``), over pixels where the clean depth is valid. F1 is
  reported both at the model's stored tau_R (chosen on validation) and at the best threshold.
- Real D435 frames (ClearGrasp): AUPRC of 1 - R over pixels with valid raw and reference depth,
  positive where |D - D_ref| > 2 cm, next to the base rate, a 5x5 local-depth-std heuristic and the
  transparent-object mask used as a score (the oracle).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from glareguard.errors import RecordingError
from glareguard.services.reliability.estimator import ReliabilityEstimator
from glareguard.services.reliability.score_dataset import depth_scale_of, load_depth, load_rgb, read_list
from glareguard.training.cache import corrupted_label, load_sequence
from glareguard.training.scoring import average_precision, f1_at, score_reliability

F32 = npt.NDArray[np.float32]


def evaluate_sequences(
    estimator: ReliabilityEstimator,
    sequences: list[Path],
    pixel_stride: int = 4,
    progress: Callable[[int], None] | None = None,
) -> dict[str, Any]:
    """AUPRC / F1 of 1 - R for corrupted pixels over whole recordings that carry clean depth."""
    estimator.setup()
    rs, ys = [], []
    per_seq = {}
    for path in sequences:
        seq = load_sequence(path)
        if seq.depth_gt_m is None:
            raise RecordingError(f"{path} has no depth_gt/: the simulated evaluation needs clean depth")
        srs, sys_ = [], []
        prev = None
        for i, d in enumerate(seq.depth_m):
            r = estimator.predict(seq.rgb[i], d, prev)
            prev = d
            corrupt, defined = corrupted_label(d, seq.depth_gt_m[i])
            sl = (slice(None, None, pixel_stride), slice(None, None, pixel_stride))
            m = defined[sl]
            srs.append(r[sl][m])
            sys_.append(corrupt[sl][m])
            if progress is not None:
                progress(1)
        sr, sy = np.concatenate(srs), np.concatenate(sys_)
        sc = score_reliability(sr, sy)
        per_seq[path.name] = {"auprc": sc.auprc, "best_f1": sc.best_f1, "base_rate": sc.base_rate}
        rs.append(sr)
        ys.append(sy)
    r_all, y_all = np.concatenate(rs), np.concatenate(ys)
    sc = score_reliability(r_all, y_all)
    return {
        "auprc": sc.auprc,
        "f1_at_tau_r": f1_at(1.0 - r_all, y_all, 1.0 - estimator.tau_r),
        "tau_r": estimator.tau_r,
        "best_f1": sc.best_f1,
        "best_f1_tau_r": sc.tau_r,
        "base_rate": sc.base_rate,
        "pixels": sc.pixels,
        "sequences": per_seq,
        "definition": (
            "AUPRC/F1 of 1-R for corrupted pixels (glareguard.metrics.corrupted_mask: hole, or "
            "|D - D_gt| > max(5 cm, 5 % D_gt)) over pixels with clean depth in [0.17, 10] m, native "
            f"resolution, every {pixel_stride}th pixel in each direction"
        ),
    }


def local_std(depth_m: F32, size: int = 5) -> F32:
    """Standard deviation of valid depth in a size x size window (0 where fewer than 2 are valid)."""
    valid = (depth_m > 0).astype(np.float64)
    d = depth_m.astype(np.float64)
    n = ndimage.uniform_filter(valid, size) * size * size
    s1 = ndimage.uniform_filter(d, size) * size * size
    s2 = ndimage.uniform_filter(d * d, size) * size * size
    var = np.where(n >= 2, (s2 - s1 * s1 / np.maximum(n, 1)) / np.maximum(n - 1, 1), 0.0)
    out: F32 = np.sqrt(np.maximum(var, 0.0)).astype(np.float32)
    return out


def evaluate_real(estimator: ReliabilityEstimator, dataset: Path, tol_m: float = 0.02) -> dict[str, Any]:
    """The real-frame check (AUPRC of 1 - R on real D435 frames) on a folder laid out like
    ``cleargrasp-d435``."""
    estimator.setup()
    scale, _ = depth_scale_of(dataset)
    depth_list = read_list(dataset / "depth.txt")
    rgb_list = read_list(dataset / "rgb.txt")
    scores: dict[str, list[npt.NDArray[np.floating]]] = {"model": [], "local_std": [], "mask": []}
    labels = []
    per_frame = []
    for (_, dname), (_, rname) in zip(depth_list, rgb_list, strict=True):
        stem = Path(dname).name
        d = load_depth(dataset / dname, scale)
        ref = load_depth(dataset / "depth_ref" / stem, scale)
        mask_path = dataset / "mask" / stem
        mask = load_rgb(mask_path)[..., 0] > 127 if mask_path.exists() else np.zeros(d.shape, dtype=bool)
        r = estimator.predict(load_rgb(dataset / rname), d, None)
        m = (d > 0) & (ref > 0)
        y = np.abs(d - ref)[m] > tol_m
        labels.append(y)
        scores["model"].append(1.0 - r[m])
        scores["local_std"].append(local_std(d)[m])
        scores["mask"].append(mask[m].astype(np.float64))
        per_frame.append(
            {
                "frame": stem,
                "pixels": int(m.sum()),
                "base_rate": float(y.mean()),
                "auprc_model": average_precision(1.0 - r[m], y),
            }
        )
    y_all = np.concatenate(labels)
    out: dict[str, Any] = {
        "pixels": int(y_all.size),
        "base_rate": float(y_all.mean()),
        "frames": per_frame,
        "definition": f"AUPRC of score over pixels with valid raw and reference depth, positive where |D - D_ref| > {tol_m} m",
    }
    for k, v in scores.items():
        out[f"auprc_{k}"] = average_precision(np.concatenate(v), y_all)
    return out
