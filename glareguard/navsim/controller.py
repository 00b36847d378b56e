"""Path following: pure pursuit towards a look-ahead point, rotating in place on large heading errors."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from glareguard.navsim.grid import GridFrame
from glareguard.navsim.robot import Pose2D, wrap_angle
from glareguard.navsim.settings import ControllerSettings, RobotSettings
from glareguard.schemas.costcodes import INSCRIBED_INFLATED_OBSTACLE, LETHAL_OBSTACLE


def nearest_index(path_xy_m: npt.NDArray[np.float64], pose: Pose2D, from_index: int, window: int = 60) -> int:
    """Index of the path point nearest the robot, searched forward from ``from_index`` (progress is monotone)."""
    n: int = int(path_xy_m.shape[0])
    lo = max(0, min(from_index, n - 1))
    hi = min(n, lo + window)
    seg = path_xy_m[lo:hi]
    d2 = (seg[:, 0] - pose.x_m) ** 2 + (seg[:, 1] - pose.y_m) ** 2
    return lo + int(np.argmin(d2))


def segment_clear(
    costs: npt.NDArray[np.uint8], frame: GridFrame, x0: float, y0: float, x1: float, y1: float
) -> bool:
    """True when no cell along the segment (sampled every half cell) has cost 253 or 254."""
    n = max(2, math.ceil(math.hypot(x1 - x0, y1 - y0) / (0.5 * frame.resolution_m)) + 1)
    t = np.linspace(0.0, 1.0, n)
    cols = np.floor((x0 + (x1 - x0) * t - frame.origin_xy_m[0]) / frame.resolution_m).astype(np.int64)
    rows = np.floor((y0 + (y1 - y0) * t - frame.origin_xy_m[1]) / frame.resolution_m).astype(np.int64)
    ok = (rows >= 0) & (rows < frame.shape[0]) & (cols >= 0) & (cols < frame.shape[1])
    vals = costs[rows[ok], cols[ok]]
    return not bool(np.any((vals == INSCRIBED_INFLATED_OBSTACLE) | (vals == LETHAL_OBSTACLE)))


def lookahead_point(
    path_xy_m: npt.NDArray[np.float64],
    pose: Pose2D,
    index: int,
    lookahead_m: float,
    costs: npt.NDArray[np.uint8] | None = None,
    frame: GridFrame | None = None,
) -> tuple[float, float]:
    """First path point from ``index`` on at least ``lookahead_m`` from the robot (else the last point).

    With a costmap, the point is pulled back along the path until the straight segment from the robot
    to it crosses no inscribed or lethal cell, so the robot does not cut corners into obstacles (pure
    pursuit's known failure); the next path point is the fallback.
    """
    seg = path_xy_m[index:]
    d = np.hypot(seg[:, 0] - pose.x_m, seg[:, 1] - pose.y_m)
    far = np.flatnonzero(d >= lookahead_m)
    k = int(far[0]) if far.size else seg.shape[0] - 1
    if costs is not None and frame is not None:
        while k > 1 and not segment_clear(
            costs, frame, pose.x_m, pose.y_m, float(seg[k, 0]), float(seg[k, 1])
        ):
            k -= 1
    return float(seg[k, 0]), float(seg[k, 1])


def follow(
    path_xy_m: npt.NDArray[np.float64],
    pose: Pose2D,
    index: int,
    goal_xy_m: tuple[float, float],
    speed_cap_mps: float,
    ctl: ControllerSettings,
    robot: RobotSettings,
    costs: npt.NDArray[np.uint8] | None = None,
    frame: GridFrame | None = None,
) -> tuple[float, float]:
    """(v, omega) command towards the look-ahead point; slows down over the last metre to the goal."""
    lx, ly = lookahead_point(path_xy_m, pose, index, ctl.lookahead_m, costs, frame)
    alpha = wrap_angle(math.atan2(ly - pose.y_m, lx - pose.x_m) - pose.yaw_rad)
    w = max(-robot.max_yaw_rate_rps, min(robot.max_yaw_rate_rps, ctl.heading_gain * alpha))
    if abs(alpha) > ctl.rotate_in_place_rad:
        return 0.0, w
    dist_goal = math.hypot(goal_xy_m[0] - pose.x_m, goal_xy_m[1] - pose.y_m)
    v = min(speed_cap_mps, robot.max_speed_mps) * max(0.2, math.cos(alpha))
    v = min(v, 0.1 + 0.5 * dist_goal)
    return v, w
