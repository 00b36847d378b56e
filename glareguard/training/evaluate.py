"""Evaluation of a shipped (ONNX) DRM-Net: held-out simulated sequences and the real D435 frames.

Torch-free: it runs the model through ``ReliabilityEstimator`` (ONNX Runtime), end to end at the
native depth resolution (preprocess, network, bilinear upsampling), as the services do.

- Simulated test sequences: AUPRC and F1 of 1 - R for corrupted pixels, the label coming from the
  recording's clean depth (``cache.corrupted_label``), over pixels where the clean depth is valid. F1 is
  reported both at the model's stored tau_R (chosen on validation) and at the best threshold.
- Real D435 frames (ClearGrasp): the scores of ``real_metrics`` (AUPRC of 1 - R for wrong-while-valid
  pixels next to a 5x5 local-depth-std heuristic and the transparent-object mask used as a score, ECE,
  missing / correct / wrong counts) per frame and pooled, and optionally a picture per frame.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from glareguard.errors import RecordingError
from glareguard.services.reliability.estimator import ReliabilityEstimator
from glareguard.services.reliability.score_dataset import depth_scale_of, load_depth, load_rgb, read_list
from glareguard.training.cache import corrupted_label, load_sequence
from glareguard.training.real_metrics import FramePixels, definitions, frame_pixels, local_std, summarize
from glareguard.training.scoring import f1_at, score_reliability

F32 = npt.NDArray[np.float32]
__all__ = ["evaluate_real", "evaluate_sequences", "local_std"]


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


def evaluate_real(
    estimator: ReliabilityEstimator,
    dataset: Path,
    figures: Path | None = None,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Score R on real frames with a reference depth (``glareguard model eval-real``).

    ``dataset`` is laid out like ``cleargrasp-d435``: ``depth.txt`` and ``rgb.txt`` (TUM lists of the
    same length, paired in order), ``depth/``, ``depth_ref/`` (same names as the depth images),
    optional ``mask/`` and ``camera.yaml`` (``depth_scale``). Frames are single views: R is computed
    without a previous frame. Scores per frame and pooled (``real_metrics.summarize``); with
    ``figures`` a picture per frame and the reliability diagram are written there.
    """
    frames = _real_frames(dataset)  # a bad layout is refused before the model loads
    estimator.setup()
    parts: list[FramePixels] = []
    per_frame: list[dict[str, Any]] = []
    for stem, rgb, depth_in, ref, mask in _load_real(dataset, frames):
        r = estimator.predict(rgb, depth_in, None)
        part = frame_pixels(depth_in, ref, r, mask)
        parts.append(part)
        row = {"frame": stem, **summarize([part])}
        if figures is not None:
            from glareguard.training.real_figures import frame_figure

            path = figures / f"{Path(stem).stem}.png"
            frame_figure(path, rgb, depth_in, ref, r, f"{dataset.name} {stem}")
            row["picture"] = path.name
        per_frame.append(row)
        if progress is not None:
            progress(stem)
    overall = summarize(parts, with_diagram=True)
    if figures is not None:
        from glareguard.training.real_figures import reliability_diagram

        path = figures / "reliability_diagram.png"
        reliability_diagram(path, overall["reliability_diagram"], f"{dataset.name}: R vs depth within 2 cm")
        overall["picture"] = path.name
    return {
        "dataset": dataset.name,
        "model_id": estimator.model_id,
        "tau_r": estimator.tau_r,
        "frames": per_frame,
        "overall": overall,
        "definitions": definitions(),
    }


def evaluate_cues(
    estimator: ReliabilityEstimator,
    dataset: Path,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """AUPRC of every local cue of ``training.cues.CUES`` for the wrong-while-valid pixels of real frames
    (``glareguard model cues``), next to the model's 1 - R, the 5x5 heuristic and, where the dataset
    has one, the transparent-object mask (an oracle), per frame and pooled; same layout as
    ``evaluate_real``."""
    from glareguard import metrics
    from glareguard.training.cues import CUES, cue_scores
    from glareguard.training.real_metrics import HEURISTIC, auprc_or_none, heuristic_reliability

    frames = _real_frames(dataset)  # a bad layout is refused before the model loads
    estimator.setup()
    pooled: dict[str, list[npt.NDArray[np.float64]]] = {}
    labels: list[npt.NDArray[np.bool_]] = []
    per_frame: list[dict[str, Any]] = []
    for stem, rgb, depth_in, ref, mask in _load_real(dataset, frames):
        wrong, valid = metrics.wrong_while_valid(depth_in, ref)
        scores = cue_scores(depth_in, rgb)
        scores["model"] = 1.0 - estimator.predict(rgb, depth_in, None).astype(np.float64)
        scores["heuristic"] = 1.0 - heuristic_reliability(depth_in).astype(np.float64)
        if mask is not None:
            scores["transparent_mask"] = mask.astype(np.float64)
        lab = wrong[valid]
        labels.append(lab)
        row: dict[str, Any] = {
            "frame": stem,
            "pixels_valid": int(valid.sum()),
            "base_rate": float(lab.mean()) if lab.size else None,
            "auprc": {},
        }
        for name, sc in scores.items():
            flat = sc[valid]
            pooled.setdefault(name, []).append(flat)
            row["auprc"][name] = auprc_or_none(flat, lab)
        per_frame.append(row)
        if progress is not None:
            progress(stem)
    all_lab = np.concatenate(labels)
    overall = {
        "pixels_valid": int(all_lab.size),
        "base_rate": float(all_lab.mean()) if all_lab.size else None,
        "auprc": {
            name: auprc_or_none(np.concatenate(parts), all_lab)
            for name, parts in pooled.items()
            if len(parts) == len(labels)  # the mask only where every frame has one
        },
    }
    return {
        "dataset": dataset.name,
        "model_id": estimator.model_id,
        "frames": per_frame,
        "overall": overall,
        "definitions": {
            **{name: text for name, (_, text) in CUES.items()},
            "model": "1 - R of the model (no previous frame)",
            "heuristic": "1 - " + HEURISTIC,
            "transparent_mask": "the dataset's transparent-object mask as a 0/1 score (an oracle)",
            "label": "wrong while valid: raw and reference depth in [0.17, 10] m, |D - D_ref| > 2 cm",
        },
    }


RealFrame = tuple[
    str,
    npt.NDArray[np.uint8],
    npt.NDArray[np.float32],
    npt.NDArray[np.float32],
    "npt.NDArray[np.bool_] | None",
]


def _load_real(dataset: Path, frames: list[tuple[str, str]]) -> Iterator[RealFrame]:
    """(name, rgb, depth m with holes 0, reference m with holes 0, transparent mask or None) for each
    (depth, rgb) pair of ``_real_frames(dataset)``."""
    scale, _ = depth_scale_of(dataset)
    for dname, rname in frames:
        stem = Path(dname).name
        d = load_depth(dataset / dname, scale)
        ref_path = dataset / "depth_ref" / stem
        if not ref_path.exists():
            raise RecordingError(f"{dataset}: no reference depth depth_ref/{stem} for {dname}")
        ref = load_depth(ref_path, scale)
        if ref.shape != d.shape:
            raise RecordingError(f"{ref_path} has shape {ref.shape}, but {dname} has {d.shape}")
        ref = np.where(np.isfinite(ref), ref, 0.0).astype(np.float32)
        mask_path = dataset / "mask" / stem
        mask = None
        if mask_path.exists():
            mask = load_rgb(mask_path)[..., 0] > 127
            if mask.shape != d.shape:
                raise RecordingError(f"{mask_path} has shape {mask.shape}, but {dname} has {d.shape}")
        rgb = load_rgb(dataset / rname)
        depth_in = np.where(np.isfinite(d), d, 0.0).astype(np.float32)
        yield stem, rgb, depth_in, ref, mask


def _real_frames(dataset: Path) -> list[tuple[str, str]]:
    """(depth name, rgb name) pairs of a real-frame folder, or a one-line error naming what is wrong."""
    layout = "expected depth.txt, rgb.txt, depth/ and depth_ref/ (like cleargrasp-d435)"
    if not dataset.exists():
        raise RecordingError(f"dataset {dataset} does not exist")
    if not dataset.is_dir():
        raise RecordingError(f"dataset {dataset} is not a folder ({layout})")
    absent = [n for n in ("depth.txt", "rgb.txt", "depth_ref") if not (dataset / n).exists()]
    if absent:
        raise RecordingError(f"dataset {dataset} lacks {', '.join(absent)}: {layout}")
    depth_list = read_list(dataset / "depth.txt")
    rgb_list = read_list(dataset / "rgb.txt")
    if not depth_list:
        raise RecordingError(f"{dataset / 'depth.txt'} lists no frames")
    if len(depth_list) != len(rgb_list):
        raise RecordingError(
            f"{dataset}: depth.txt lists {len(depth_list)} frames but rgb.txt {len(rgb_list)} "
            "(real frames are paired in order)"
        )
    return [(d, r) for (_, d), (_, r) in zip(depth_list, rgb_list, strict=True)]
