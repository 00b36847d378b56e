"""Emergency stop (a Nav2 collision-monitor "stop" polygon): lethal cells in a box ahead of the robot.

The box reaches from the robot's centre to ``r + stop_distance`` ahead and is as wide as the footprint
less one cell (2 r - res): a lethal cell whose centre is inside it would overlap the footprint on the
way, while a path the planner kept outside the inscribed radius (every cell > r from lethal centres)
passes without stopping. Only lethal cells (254: a cell the map holds as occupied) count; inflation does not stop the robot.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from glareguard.navsim.grid import GridFrame
from glareguard.navsim.robot import Pose2D
from glareguard.schemas.costcodes import LETHAL_OBSTACLE

LETHAL = LETHAL_OBSTACLE


def lethal_ahead(
    costs: npt.NDArray[np.uint8], frame: GridFrame, pose: Pose2D, radius_m: float, stop_distance_m: float
) -> bool:
    """True when a lethal cell's centre lies inside the stop box of the robot at ``pose``."""
    reach = radius_m + stop_distance_m
    res = frame.resolution_m
    r0, c0 = frame.cell_of(pose.x_m - reach, pose.y_m - reach)
    r1, c1 = frame.cell_of(pose.x_m + reach, pose.y_m + reach)
    rows, cols = frame.shape
    r0, r1 = max(r0, 0), min(r1 + 1, rows)
    c0, c1 = max(c0, 0), min(c1 + 1, cols)
    if r0 >= r1 or c0 >= c1:
        return False
    window = costs[r0:r1, c0:c1]
    rr, cc = np.nonzero(window == LETHAL)
    if rr.size == 0:
        return False
    dx = frame.origin_xy_m[0] + (cc + c0 + 0.5) * res - pose.x_m
    dy = frame.origin_xy_m[1] + (rr + r0 + 0.5) * res - pose.y_m
    ch, sh = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
    fwd = dx * ch + dy * sh
    lat = -dx * sh + dy * ch
    half = radius_m - 0.5 * res
    return bool(np.any((fwd >= 0.0) & (fwd <= reach) & (np.abs(lat) <= half)))
