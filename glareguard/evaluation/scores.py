"""Costmap scores of one trial with the definitions of ``glareguard.metrics`` (FOR, FSR, obstacle recall)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from glareguard import metrics


def costmap_scores(
    state: npt.NDArray[np.int8],
    reference: npt.NDArray[np.bool_],
    region: npt.NDArray[np.bool_],
    surface: npt.NDArray[np.bool_],
) -> dict[str, float]:
    """FOR, FSR, obstacle recall and the cell counts behind them, all arrays on the reference grid.

    ``state`` int8 (rows, cols) -1/0/1 hysteresis layer; ``reference`` bool true occupancy; ``region``
    bool cells the clean reference depth observed; ``surface`` bool obstacle cells the clean depth
    mapped (see ``region.AlignedMaps``): obstacle recall uses it as its region, and
    ``obstacle_recall_all`` the whole observed region.
    """
    free_eval = region & ~reference & ~metrics.dilate1(reference)
    return {
        "FOR": metrics.false_obstacle_rate(state, reference, region),
        "FSR": metrics.free_space_recall(state, reference, region),
        "obstacle_recall": metrics.obstacle_recall(state, reference, surface),
        "obstacle_recall_all": metrics.obstacle_recall(state, reference, region),
        "n_free_cells": int(free_eval.sum()),
        "n_obstacle_cells": int((surface & reference).sum()),
    }
