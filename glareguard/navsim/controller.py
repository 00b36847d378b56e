"""Path following: pure pursuit towards a look-ahead point, rotating in place on large heading errors."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from glareguard.navsim.robot import Pose2D, wrap_angle
from glareguard.navsim.settings import ControllerSettings, RobotSettings


def nearest_index(path_xy_m: npt.NDArray[np.float64], pose: Pose2D, from_index: int, window: int = 60) -> int:
    """Index of the path point nearest the robot, searched forward from ``from_index`` (progress is monotone)."""
    n: int = int(path_xy_m.shape[0])
    lo = max(0, min(from_index, n - 1))
    hi = min(n, lo + window)
    seg = path_xy_m[lo:hi]
    d2 = (seg[:, 0] - pose.x_m) ** 2 + (seg[:, 1] - pose.y_m) ** 2
    return lo + int(np.argmin(d2))


def lookahead_point(
    path_xy_m: npt.NDArray[np.float64], pose: Pose2D, index: int, lookahead_m: float
) -> tuple[float, float]:
    """First path point from ``index`` on that is at least ``lookahead_m`` from the robot (else the last point)."""
    seg = path_xy_m[index:]
    d = np.hypot(seg[:, 0] - pose.x_m, seg[:, 1] - pose.y_m)
    far = np.flatnonzero(d >= lookahead_m)
    k = int(far[0]) if far.size else seg.shape[0] - 1
    return float(seg[k, 0]), float(seg[k, 1])


def follow(
    path_xy_m: npt.NDArray[np.float64],
    pose: Pose2D,
    index: int,
    goal_xy_m: tuple[float, float],
    speed_cap_mps: float,
    ctl: ControllerSettings,
    robot: RobotSettings,
) -> tuple[float, float]:
    """(v, omega) command towards the look-ahead point; slows down over the last metre to the goal."""
    lx, ly = lookahead_point(path_xy_m, pose, index, ctl.lookahead_m)
    alpha = wrap_angle(math.atan2(ly - pose.y_m, lx - pose.x_m) - pose.yaw_rad)
    w = max(-robot.max_yaw_rate_rps, min(robot.max_yaw_rate_rps, ctl.heading_gain * alpha))
    if abs(alpha) > ctl.rotate_in_place_rad:
        return 0.0, w
    dist_goal = math.hypot(goal_xy_m[0] - pose.x_m, goal_xy_m[1] - pose.y_m)
    v = min(speed_cap_mps, robot.max_speed_mps) * max(0.2, math.cos(alpha))
    v = min(v, 0.1 + 0.5 * dist_goal)
    return v, w
