"""Aligning a method's costmap with the reference map, and the evaluation region (docs/design.md section 4).

The engine's window and the reference map both lie on the world cell lattice at the same resolution,
so ``glareguard.metrics.align_grid`` pastes one into the other. The evaluation region is the set of
cells that the clean reference depth observes along the same trajectory: a second engine fed with
``depth_gt_m`` (same projection, band and ranges as the method) has a cell observed (state != -1)
exactly when an ideal sensor would have given it evidence.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from glareguard import metrics


@dataclass(frozen=True)
class AlignedMaps:
    """Method state and reference occupancy on the reference map's cells.

    ``state`` int8 (rows, cols) -1/0/1 of the method (unknown outside its window); ``reference`` bool
    (rows, cols) true occupancy; ``region`` bool (rows, cols) cells the clean depth observed;
    ``surface`` bool (rows, cols) cells the clean depth's fusion holds occupied at the end: the obstacle
    surfaces an ideal sensor mapped. Obstacle recall is scored on ``surface``: the 2-D ray clearing of
    every method (Nav2's ObstacleLayer behaves alike) passes over the interior of obstacles lower than
    the rays' endpoints, so such interior cells are "observed" as free by the ideal sensor too, and
    counting them would cap every method's recall near 0.6 for a reason common to all.
    """

    state: npt.NDArray[np.int8]
    reference: npt.NDArray[np.bool_]
    region: npt.NDArray[np.bool_]
    surface: npt.NDArray[np.bool_]


def align(
    state: npt.NDArray[np.int8],
    state_origin_xy_m: tuple[float, float],
    observed_state: npt.NDArray[np.int8],
    observed_origin_xy_m: tuple[float, float],
    reference: npt.NDArray[np.bool_],
    reference_origin_xy_m: tuple[float, float],
    resolution_m: float,
) -> AlignedMaps:
    """Bring the method's state and the clean-depth observation state onto the reference grid."""
    shape = (int(reference.shape[0]), int(reference.shape[1]))
    s = metrics.align_grid(state, state_origin_xy_m, resolution_m, reference_origin_xy_m, shape, -1)
    o = metrics.align_grid(
        observed_state, observed_origin_xy_m, resolution_m, reference_origin_xy_m, shape, -1
    )
    return AlignedMaps(
        state=np.asarray(s, np.int8),
        reference=np.asarray(reference, bool),
        region=np.asarray(o != -1, bool),
        surface=np.asarray(o == 1, bool),
    )
