"""Nav2 InflationLayer on the hysteresis layer: costs from the distance to the nearest occupied cell.

Cost of a cell at distance d (metres, between cell centres, d = cells * resolution) from the nearest
occupied cell, as Nav2 ``InflationLayer::computeCost``: d = 0 -> 254 (lethal); d <= inscribed radius ->
253; else floor(252 exp(-k (d - r_inscribed))), for cells within ceil(inflation_radius / resolution)
cells; beyond that the cell is not inflated (0 if free). Unknown cells (state -1) keep 255 unless the
inflation cost is >= 253 (Nav2 ``inflate_unknown: false``; with ``inflate_unknown`` any cost > 0 wins).

Two implementations give identical costs: ``inflate_numpy`` (Euclidean distance transform, scipy) is
the reference; ``inflate`` (numba) stamps a precomputed cost kernel around each occupied cell that
has a non-occupied 4-neighbour. That is exact: the nearest occupied cell of any other cell q always has
a free neighbour towards q (stepping from it towards q gets strictly closer).
"""

from __future__ import annotations

import math

import numba
import numpy as np
import numpy.typing as npt
from scipy import ndimage

from glareguard.schemas.costcodes import INSCRIBED_INFLATED_OBSTACLE, LETHAL_OBSTACLE, NO_INFORMATION
from glareguard.services.fusion.settings import InflationSettings

U8 = npt.NDArray[np.uint8]


def radius_cells(inflation_radius_m: float, resolution_m: float) -> int:
    """ceil(radius / resolution) like Nav2's cellDistance, absorbing float noise (0.55 / 0.05 = 11.000...2)."""
    return max(0, math.ceil(inflation_radius_m / resolution_m - 1e-9))


def nav2_cost(distance_cells: npt.NDArray[np.float64], resolution_m: float, cfg: InflationSettings) -> U8:
    """Nav2 computeCost for distances in cells (float64 array); cells beyond the radius get 0."""
    d_m = distance_cells * resolution_m
    factor = np.exp(-1.0 * cfg.cost_scaling_factor * (d_m - cfg.inscribed_radius_m))
    cost = np.floor((INSCRIBED_INFLATED_OBSTACLE - 1) * factor)
    cost = np.where(d_m <= cfg.inscribed_radius_m, INSCRIBED_INFLATED_OBSTACLE, cost)
    cost = np.where(distance_cells == 0.0, LETHAL_OBSTACLE, cost)
    cost = np.where(distance_cells <= radius_cells(cfg.inflation_radius_m, resolution_m), cost, 0)
    out: U8 = cost.astype(np.uint8)
    return out


def cost_kernel(resolution_m: float, cfg: InflationSettings) -> U8:
    """(2R+1, 2R+1) uint8 costs of the offsets around one occupied cell, R = radius in cells."""
    rad = radius_cells(cfg.inflation_radius_m, resolution_m)
    off = np.arange(-rad, rad + 1, dtype=np.float64)
    dist = np.sqrt(off[:, None] ** 2 + off[None, :] ** 2)
    return nav2_cost(dist, resolution_m, cfg)


def _combine_unknown(costs: U8, state: npt.NDArray[np.int8], inflate_unknown: bool) -> U8:
    unknown = state < 0
    keep_unknown = unknown & (costs == 0 if inflate_unknown else costs < INSCRIBED_INFLATED_OBSTACLE)
    out = costs.copy()
    out[keep_unknown] = NO_INFORMATION
    return out


def inflate_numpy(state: npt.NDArray[np.int8], resolution_m: float, cfg: InflationSettings) -> U8:
    """Reference: uint8 (rows, cols) Nav2 costs from int8 state via an exact Euclidean distance transform."""
    occupied = state == 1
    if not occupied.any():
        costs = np.zeros(state.shape, np.uint8)
    else:
        dist = ndimage.distance_transform_edt(~occupied)
        costs = nav2_cost(np.asarray(dist, np.float64), resolution_m, cfg)
    return _combine_unknown(costs, state, cfg.inflate_unknown)


@numba.njit(cache=True, nogil=True)
def _stamp(state: npt.NDArray[np.int8], kernel: U8, inflate_unknown: bool, out: U8) -> None:
    rows, cols = state.shape
    rad = kernel.shape[0] // 2
    out[:, :] = 0
    for r in range(rows):
        for c in range(cols):
            if state[r, c] != 1:
                continue
            # Interior occupied cells (all 4-neighbours occupied or outside) are never the nearest.
            if (
                (r == 0 or state[r - 1, c] == 1)
                and (r == rows - 1 or state[r + 1, c] == 1)
                and (c == 0 or state[r, c - 1] == 1)
                and (c == cols - 1 or state[r, c + 1] == 1)
            ):
                out[r, c] = 254
                continue
            r0 = max(r - rad, 0)
            r1 = min(r + rad + 1, rows)
            c0 = max(c - rad, 0)
            c1 = min(c + rad + 1, cols)
            for rr in range(r0, r1):
                kr = rr - r + rad
                for cc in range(c0, c1):
                    k = kernel[kr, cc - c + rad]
                    if k > out[rr, cc]:
                        out[rr, cc] = k
    threshold = 1 if inflate_unknown else 253
    for r in range(rows):
        for c in range(cols):
            if state[r, c] < 0 and out[r, c] < threshold:
                out[r, c] = 255


class Inflater:
    """Numba inflation with the cost kernel of ``cfg`` precomputed; ``inflate(state)`` -> uint8 costs."""

    def __init__(self, resolution_m: float, cfg: InflationSettings) -> None:
        self.kernel = cost_kernel(resolution_m, cfg)
        self.inflate_unknown = cfg.inflate_unknown

    def inflate(self, state: npt.NDArray[np.int8], out: U8 | None = None) -> U8:
        """uint8 (rows, cols) Nav2 costs of int8 ``state``; writes into ``out`` when given."""
        if out is None:
            out = np.empty(state.shape, np.uint8)
        _stamp(state, self.kernel, self.inflate_unknown, out)
        return out
