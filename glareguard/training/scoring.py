"""Reliability-map scores: AUPRC and F1 of 1 - R for corrupted pixels, and the tau_R that maximises F1.

Thin wrappers over ``glareguard.metrics`` (where the definitions live once): AUPRC = average precision,
best F1 = the largest F1 over the thresholds "corrupted when 1 - R >= t"; tau_R = 1 - that t.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from glareguard import metrics


def average_precision(scores: npt.NDArray[np.floating], labels: npt.NDArray[np.bool_]) -> float:
    """AUPRC as ``glareguard.metrics.auprc`` defines it; NaN when there are no positives or no pixels."""
    if scores.size == 0:
        return float("nan")
    return metrics.auprc(scores, np.asarray(labels, dtype=bool))


def best_f1_threshold(scores: npt.NDArray[np.floating], labels: npt.NDArray[np.bool_]) -> tuple[float, float]:
    """(best F1, score threshold t) with prediction "positive when score >= t" (``metrics.best_f1``)."""
    if scores.size == 0:
        return float("nan"), float("nan")
    return metrics.best_f1(scores, np.asarray(labels, dtype=bool))


def f1_at(scores: npt.NDArray[np.floating], labels: npt.NDArray[np.bool_], threshold: float) -> float:
    """F1 of "positive when score >= threshold" (``metrics.f1_at``)."""
    return metrics.f1_at(scores, np.asarray(labels, dtype=bool), threshold)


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
