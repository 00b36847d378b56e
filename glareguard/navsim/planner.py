"""Global planner: 8-connected A* on Nav2 costs, the search Nav2's NavFn does with Dijkstra.

Step cost between neighbouring cells = step length (1 or sqrt 2 cells) * (1 + w * c / 252), with c the
cost of the cell entered: inflated cells are dearer so paths keep off obstacles; cells with
c >= 253 (inscribed or lethal: the footprint would touch an obstacle) are blocked; unknown cells (255)
count as ``unknown_cost`` (Nav2 ``allow_unknown``). The octile distance is an admissible heuristic
because every step costs at least its length, so A* returns the same cost as Dijkstra.

Two Nav2 behaviours keep the robot from dead-locking on its own map: cells blocked within
``escape_radius_cells`` of the start are traversable at the highest inflated cost (the robot may drive
out of an inflated zone it finds itself in), and the search ends at the first free cell within
``goal_radius_cells`` of the goal (a goal inside a blocked cell is reached at its edge).
"""

from __future__ import annotations

import heapq
import math

import numba
import numpy as np
import numpy.typing as npt

from glareguard.errors import InputError
from glareguard.navsim.settings import PlannerSettings
from glareguard.schemas.costcodes import INSCRIBED_INFLATED_OBSTACLE, NO_INFORMATION

U8 = npt.NDArray[np.uint8]
I64 = npt.NDArray[np.int64]

BLOCKED_COST = INSCRIBED_INFLATED_OBSTACLE
UNKNOWN = NO_INFORMATION


@numba.njit(cache=True, nogil=True)
def _astar(
    costs: U8,
    sr: int,
    sc: int,
    gr: int,
    gc: int,
    cost_weight: float,
    unknown_cost: float,
    escape_radius: int,
    goal_radius: int,
) -> npt.NDArray[np.int64]:
    rows, cols = costs.shape
    n = rows * cols
    g = np.full(n, np.inf)
    parent = np.full(n, -1, np.int64)
    closed = np.zeros(n, np.bool_)
    dr = np.array([-1, -1, -1, 0, 0, 1, 1, 1])
    dc = np.array([-1, 0, 1, -1, 1, -1, 0, 1])
    dl = np.array([math.sqrt(2.0), 1.0, math.sqrt(2.0), 1.0, 1.0, math.sqrt(2.0), 1.0, math.sqrt(2.0)])
    start = sr * cols + sc
    g[start] = 0.0
    heap = [(0.0, start)]
    found = -1
    esc2 = escape_radius * escape_radius
    goal2 = goal_radius * goal_radius
    while len(heap) > 0:
        _f, cur = heapq.heappop(heap)
        if closed[cur]:
            continue
        closed[cur] = True
        r = cur // cols
        c = cur - r * cols
        if (r - gr) * (r - gr) + (c - gc) * (c - gc) <= goal2:
            cv = costs[r, c]
            if cv < BLOCKED_COST or cv == UNKNOWN or cur == start:
                found = cur
                break
        for k in range(8):
            nr = r + dr[k]
            nc = c + dc[k]
            if nr < 0 or nr >= rows or nc < 0 or nc >= cols:
                continue
            nidx = nr * cols + nc
            if closed[nidx]:
                continue
            cv = costs[nr, nc]
            if cv == UNKNOWN:
                cell_cost = unknown_cost
            elif cv >= BLOCKED_COST:
                if (nr - sr) * (nr - sr) + (nc - sc) * (nc - sc) > esc2:
                    continue
                cell_cost = 252.0
            else:
                cell_cost = float(cv)
            ng = g[cur] + dl[k] * (1.0 + cost_weight * cell_cost / 252.0)
            if ng < g[nidx]:
                g[nidx] = ng
                parent[nidx] = cur
                ar = abs(nr - gr)
                ac = abs(nc - gc)
                h = max(ar, ac) + (math.sqrt(2.0) - 1.0) * min(ar, ac) - goal_radius
                if h < 0.0:
                    h = 0.0
                heapq.heappush(heap, (ng + h, nidx))
    if found < 0:
        return np.empty((0, 2), np.int64)
    length = 1
    cur = found
    while parent[cur] >= 0:
        cur = parent[cur]
        length += 1
    out = np.empty((length, 2), np.int64)
    cur = found
    for i in range(length - 1, -1, -1):
        out[i, 0] = cur // cols
        out[i, 1] = cur - (cur // cols) * cols
        cur = parent[cur]
    return out


def plan_path(
    costs: U8,
    start_rc: tuple[int, int],
    goal_rc: tuple[int, int],
    settings: PlannerSettings,
    escape_radius_cells: int = 0,
    goal_radius_cells: int = 0,
) -> I64 | None:
    """Cells (K, 2) int64 (row, col) from start to goal on uint8 Nav2 ``costs`` (rows, cols), or None.

    Start and goal must lie inside the grid (InputError otherwise). None means no path exists.
    """
    costs = np.asarray(costs)
    if costs.ndim != 2 or costs.dtype != np.uint8:
        raise InputError(f"costs must be uint8 (rows, cols), got {costs.dtype} {costs.shape}")
    rows, cols = costs.shape
    for name, (r, c) in (("start", start_rc), ("goal", goal_rc)):
        if not (0 <= r < rows and 0 <= c < cols):
            raise InputError(f"{name} cell {(r, c)} lies outside the {rows}x{cols} grid")
    if escape_radius_cells < 0 or goal_radius_cells < 0:
        raise InputError("escape_radius_cells and goal_radius_cells must be >= 0")
    path = _astar(
        np.ascontiguousarray(costs),
        int(start_rc[0]),
        int(start_rc[1]),
        int(goal_rc[0]),
        int(goal_rc[1]),
        float(settings.cost_weight),
        float(settings.unknown_cost),
        int(escape_radius_cells),
        int(goal_radius_cells),
    )
    if path.shape[0] == 0:
        return None
    return path


def path_length_m(points_xy_m: npt.NDArray[np.float64]) -> float:
    """Length of a polyline given as (K, 2) world points."""
    pts = np.asarray(points_xy_m, dtype=np.float64).reshape(-1, 2)
    if pts.shape[0] < 2:
        return 0.0
    return float(np.sum(np.hypot(np.diff(pts[:, 0]), np.diff(pts[:, 1]))))


def path_blocked(costs: U8, cells: I64, from_index: int = 0) -> bool:
    """True when any cell of the path from ``from_index`` on has cost >= 253 (inscribed or lethal)."""
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)[from_index:]
    if cells.shape[0] == 0:
        return False
    vals = costs[cells[:, 0], cells[:, 1]]
    return bool(np.any((vals >= BLOCKED_COST) & (vals != UNKNOWN)))
