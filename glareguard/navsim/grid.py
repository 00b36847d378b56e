"""Where a costmap array sits in the world: origin, resolution, and cell <-> world conversions.

Row-major like nav_msgs/OccupancyGrid: row = y index, col = x index, cell (0, 0) has its outer corner at
``origin_xy_m``; the centre of cell (r, c) is origin + ((c + 0.5) res, (r + 0.5) res).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from glareguard.errors import InputError


@dataclass(frozen=True)
class GridFrame:
    """Placement of a (rows, cols) grid in the world x-y plane."""

    origin_xy_m: tuple[float, float]
    resolution_m: float
    shape: tuple[int, int]

    def __post_init__(self) -> None:
        if not self.resolution_m > 0.0:
            raise InputError(f"resolution_m must be positive, got {self.resolution_m}")
        if len(self.shape) != 2 or self.shape[0] <= 0 or self.shape[1] <= 0:
            raise InputError(f"shape must be (rows, cols) with both > 0, got {self.shape}")

    def cell_of(self, x_m: float, y_m: float) -> tuple[int, int]:
        """(row, col) containing the point; may lie outside the grid (see ``inside``)."""
        col = math.floor((x_m - self.origin_xy_m[0]) / self.resolution_m)
        row = math.floor((y_m - self.origin_xy_m[1]) / self.resolution_m)
        return row, col

    def inside(self, row: int, col: int) -> bool:
        """True when (row, col) is a cell of the grid."""
        return 0 <= row < self.shape[0] and 0 <= col < self.shape[1]

    def centre_of(self, row: int, col: int) -> tuple[float, float]:
        """World (x, y) of the centre of cell (row, col)."""
        return (
            self.origin_xy_m[0] + (col + 0.5) * self.resolution_m,
            self.origin_xy_m[1] + (row + 0.5) * self.resolution_m,
        )

    def centres_of(self, cells: npt.NDArray[np.int64]) -> npt.NDArray[np.float64]:
        """(K, 2) world x, y of the centres of (K, 2) int64 (row, col) cells."""
        cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
        out = np.empty((cells.shape[0], 2), np.float64)
        out[:, 0] = self.origin_xy_m[0] + (cells[:, 1] + 0.5) * self.resolution_m
        out[:, 1] = self.origin_xy_m[1] + (cells[:, 0] + 0.5) * self.resolution_m
        return out
