"""Nav2 cost codes and the costmap -> nav_msgs/OccupancyGrid value conversion: part of the wire contract
(a Costmap carries both layers) and what every consumer of costs (monitor, navigation, ROS) reads."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FREE_SPACE = 0
INSCRIBED_INFLATED_OBSTACLE = 253
LETHAL_OBSTACLE = 254
NO_INFORMATION = 255


def _conversion_table() -> npt.NDArray[np.int8]:
    # Nav2's Costmap2DPublisher table: 0 -> 0, 253 -> 99, 254 -> 100, 255 -> -1,
    # v in 1..252 -> 1 + floor(97 (v - 1) / 251).
    table = np.zeros(256, np.int8)
    v = np.arange(1, 253)
    table[1:253] = 1 + (97 * (v - 1)) // 251
    table[INSCRIBED_INFLATED_OBSTACLE] = 99
    table[LETHAL_OBSTACLE] = 100
    table[NO_INFORMATION] = -1
    return table


OCCUPANCY_GRID_TABLE: npt.NDArray[np.int8] = _conversion_table()


def costs_to_occupancy_grid(costs: npt.NDArray[np.uint8]) -> npt.NDArray[np.int8]:
    """uint8 Nav2 costs (any shape) -> int8 OccupancyGrid values 0..100, -1 unknown (same shape)."""
    arr = np.asarray(costs)
    if arr.dtype != np.uint8:
        from glareguard.errors import InputError

        raise InputError(f"costs must be uint8 Nav2 codes, got dtype {arr.dtype}")
    out: npt.NDArray[np.int8] = OCCUPANCY_GRID_TABLE.take(arr)  # a lookup; take is faster than indexing
    return out
