"""RollingGrid: a world-anchored square window of cells that follows the robot.

The window is anchored to the world cell lattice: cell (row, col) of the window is world cell
(origin_iy + row, origin_ix + col), i.e. the world square [ix * res, (ix + 1) * res) x [iy * res, ...).
When the robot moves into another cell the window shifts by whole cells: content that stays inside the
window keeps its world position, and newly exposed cells are reset to their fill value (prior 0.5,
unknown). Any number of same-shaped layers (2-D or 2-D x depth, e.g. TSDF voxel columns) move together.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt


def _shift(arr: npt.NDArray[np.generic], drow: int, dcol: int, fill: float) -> None:
    """In place: new[r, c] = old[r + drow, c + dcol]; cells without an old source get ``fill``."""
    rows, cols = arr.shape[0], arr.shape[1]
    if abs(drow) >= rows or abs(dcol) >= cols:
        arr[...] = fill
        return
    src_r = slice(max(drow, 0), rows + min(drow, 0))
    dst_r = slice(max(-drow, 0), rows + min(-drow, 0))
    src_c = slice(max(dcol, 0), cols + min(dcol, 0))
    dst_c = slice(max(-dcol, 0), cols + min(-dcol, 0))
    moved = arr[src_r, src_c].copy()
    arr[...] = fill
    arr[dst_r, dst_c] = moved


class RollingGrid:
    """Square window of ``cells`` x ``cells`` at ``resolution_m`` holding named layers.

    ``layers[name]`` is an array whose first two axes are (rows, cols) = (y, x); ``fills[name]`` is the
    value exposed cells get. ``origin_ix``/``origin_iy`` are the world cell indices of window cell (0, 0).
    """

    def __init__(self, cells: int, resolution_m: float) -> None:
        if cells <= 0 or resolution_m <= 0.0:
            raise ValueError("cells and resolution_m must be positive")
        self.cells = cells
        self.resolution_m = resolution_m
        self.origin_ix = -(cells // 2)
        self.origin_iy = -(cells // 2)
        self.layers: dict[str, npt.NDArray[np.generic]] = {}
        self.fills: dict[str, float] = {}

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols)."""
        return (self.cells, self.cells)

    @property
    def origin_xy_m(self) -> tuple[float, float]:
        """World (x, y) of the outer corner of cell (0, 0)."""
        return (self.origin_ix * self.resolution_m, self.origin_iy * self.resolution_m)

    def add_layer(
        self, name: str, dtype: npt.DTypeLike, fill: float, depth: int = 0
    ) -> npt.NDArray[np.generic]:
        """Create a layer of shape (rows, cols) or (rows, cols, depth) filled with ``fill``."""
        shape: tuple[int, ...] = self.shape if depth == 0 else (*self.shape, depth)
        arr: npt.NDArray[np.generic] = np.full(shape, fill, dtype=dtype)
        self.layers[name] = arr
        self.fills[name] = fill
        return arr

    def world_cell(self, x_m: float, y_m: float) -> tuple[int, int]:
        """World cell indices (ix, iy) containing the point (x_m, y_m)."""
        return (math.floor(x_m / self.resolution_m), math.floor(y_m / self.resolution_m))

    def cell_of(self, x_m: float, y_m: float) -> tuple[int, int] | None:
        """Window (row, col) containing (x_m, y_m), or None outside the window."""
        ix, iy = self.world_cell(x_m, y_m)
        row, col = iy - self.origin_iy, ix - self.origin_ix
        if 0 <= row < self.cells and 0 <= col < self.cells:
            return (row, col)
        return None

    def origin_for(self, x_m: float, y_m: float) -> tuple[int, int]:
        """Origin (ix, iy) of the window centred on the cell containing (x_m, y_m)."""
        ix, iy = self.world_cell(x_m, y_m)
        half = self.cells // 2
        return (ix - half, iy - half)

    def recenter(self, x_m: float, y_m: float) -> bool:
        """Shift the window by whole cells so that (x_m, y_m) is in its centre cell; True if it moved."""
        new_ix, new_iy = self.origin_for(x_m, y_m)
        dcol, drow = new_ix - self.origin_ix, new_iy - self.origin_iy
        if dcol == 0 and drow == 0:
            return False
        for name, arr in self.layers.items():
            _shift(arr, drow, dcol, self.fills[name])
        self.origin_ix, self.origin_iy = new_ix, new_iy
        return True

    def reset(self) -> None:
        """Every layer back to its fill value; origin unchanged."""
        for name, arr in self.layers.items():
            arr[...] = self.fills[name]
