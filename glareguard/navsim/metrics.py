"""Navigation metrics of the paper's Tables V and IX, each defined once here (the report prints these).

All take lists of ``TrialResult`` (``glareguard.navsim.trial``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from glareguard.navsim.trial import TrialResult

DETOUR_PLR = 1.2


def stops_per_10m(trials: Sequence[TrialResult]) -> float:
    """Emergency stops per 10 m: total emergency stops over all trials / total distance driven x 10.

    An emergency stop is one transition into the stopped state, caused by a lethal cell inside the
    footprint-wide box up to the stop distance ahead while the robot commanded forward motion.
    NaN when no trial drove at all.
    """
    dist = sum(t.distance_m for t in trials)
    return float("nan") if dist <= 0.0 else 10.0 * sum(t.stops for t in trials) / dist


def success_rate(trials: Sequence[TrialResult]) -> float:
    """Success rate (%): trials that reached the goal (within the goal tolerance), without any contact
    of the footprint with the true geometry, within the time limit, over all trials."""
    return float("nan") if not trials else 100.0 * sum(t.success for t in trials) / len(trials)


def collisions(trials: Sequence[TrialResult]) -> int:
    """Collisions: trials that ended with the footprint touching the true geometry (glass included)."""
    return sum(t.collision for t in trials)


def path_length_ratio(trial: TrialResult) -> float:
    """Path length ratio (PLR): distance driven / length of the planner's path on the true-geometry costmap."""
    return trial.distance_m / trial.optimal_length_m


def is_detour(trial: TrialResult) -> bool:
    """Detour: a completed trial whose path length ratio is at least ``DETOUR_PLR`` (1.2)."""
    return path_length_ratio(trial) >= DETOUR_PLR


def paired(a: Sequence[TrialResult], b: Sequence[TrialResult]) -> list[tuple[TrialResult, TrialResult]]:
    """Paired completed trials: the i-th trials of ``a`` and ``b`` (same start-goal pair) both succeeded."""
    if len(a) != len(b):
        raise ValueError(f"paired trials need equal lengths, got {len(a)} and {len(b)}")
    return [(x, y) for x, y in zip(a, b, strict=True) if x.success and y.success]


def mean_std(values: Sequence[float]) -> tuple[float, float]:
    """(mean, sample standard deviation); NaN for empty input, std 0 for a single value."""
    if not values:
        return (math.nan, math.nan)
    arr = np.asarray(values, dtype=np.float64)
    return float(arr.mean()), float(arr.std(ddof=1)) if arr.size > 1 else 0.0
