"""Reliability-map scores: AUPRC and F1 of 1 - R for corrupted pixels, and the tau_R that maximises F1.

Pure numpy. Uses ``glareguard.metrics.auprc`` / ``best_f1`` when that module provides them, so the
number is defined once in the code base; the fallbacks below implement the same definitions:
AUPRC = average precision (sum over positives ranked by score of precision at that rank / positives),
best F1 = the largest F1 over all score thresholds "corrupted when 1 - R >= t".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

_F64 = npt.NDArray[np.float64]


def _pr_curve(scores: _F64, labels: npt.NDArray[np.bool_]) -> tuple[_F64, _F64, _F64]:
    order = np.argsort(-scores, kind="stable")
    s = scores[order]
    y = labels[order].astype(np.float64)
    tp = np.cumsum(y)
    fp = np.cumsum(1.0 - y)
    # keep the last index of each distinct score (ties share one threshold)
    last = np.r_[np.nonzero(np.diff(s))[0], s.size - 1]
    return s[last], tp[last], fp[last]


def average_precision(scores: npt.NDArray[np.floating], labels: npt.NDArray[np.bool_]) -> float:
    """AUPRC as average precision; NaN when there are no positives."""
    pos = float(np.sum(labels))
    if pos == 0 or scores.size == 0:
        return float("nan")
    _thr, tp, fp = _pr_curve(np.asarray(scores, dtype=np.float64), np.asarray(labels, dtype=bool))
    precision = tp / np.maximum(tp + fp, 1e-12)
    recall = tp / pos
    d_recall = np.diff(np.r_[0.0, recall])
    return float(np.sum(d_recall * precision))


def best_f1_threshold(scores: npt.NDArray[np.floating], labels: npt.NDArray[np.bool_]) -> tuple[float, float]:
    """(best F1, score threshold t) with prediction "positive when score >= t"."""
    pos = float(np.sum(labels))
    if pos == 0 or scores.size == 0:
        return float("nan"), float("nan")
    thr, tp, fp = _pr_curve(np.asarray(scores, dtype=np.float64), np.asarray(labels, dtype=bool))
    f1 = 2 * tp / np.maximum(tp + fp + pos, 1e-12)
    i = int(np.argmax(f1))
    return float(f1[i]), float(thr[i])


def f1_at(scores: npt.NDArray[np.floating], labels: npt.NDArray[np.bool_], threshold: float) -> float:
    """F1 of "positive when score >= threshold"."""
    pred = scores >= threshold
    tp = float(np.sum(pred & labels))
    denom = float(np.sum(pred)) + float(np.sum(labels))
    return 2 * tp / denom if denom > 0 else float("nan")


@dataclass(frozen=True)
class ReliabilityScores:
    """AUPRC and F1 of 1 - R for corrupted pixels; ``tau_r`` = 1 - the best-F1 score threshold."""

    auprc: float
    best_f1: float
    tau_r: float
    positives: int
    pixels: int

    @property
    def base_rate(self) -> float:
        return self.positives / self.pixels if self.pixels else float("nan")


def score_reliability(
    reliability: npt.NDArray[np.floating], corrupted: npt.NDArray[np.bool_]
) -> ReliabilityScores:
    """Scores of flat arrays of R and the corrupted label (same length)."""
    scores = 1.0 - np.asarray(reliability, dtype=np.float64).ravel()
    labels = np.asarray(corrupted, dtype=bool).ravel()
    ap = average_precision(scores, labels)
    f1, thr = best_f1_threshold(scores, labels)
    return ReliabilityScores(
        auprc=ap, best_f1=f1, tau_r=float(1.0 - thr), positives=int(labels.sum()), pixels=int(labels.size)
    )
