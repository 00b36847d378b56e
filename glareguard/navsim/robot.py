"""Differential-drive kinematics: a unicycle with speed, yaw-rate and acceleration limits."""

from __future__ import annotations

import math
from dataclasses import dataclass

from glareguard.navsim.settings import RobotSettings


@dataclass(frozen=True)
class Pose2D:
    """Robot base pose in the world x-y plane; ``yaw_rad`` counter-clockwise from +x."""

    x_m: float
    y_m: float
    yaw_rad: float


def wrap_angle(a: float) -> float:
    """Angle in [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def limit_command(
    v_mps: float, w_rps: float, prev_v_mps: float, dt_s: float, cfg: RobotSettings
) -> tuple[float, float]:
    """Clamp a (v, omega) command to the robot's limits; v is forward-only and rate-limited by max accel.

    Braking to zero is always allowed at once (an emergency stop does not wait for deceleration).
    """
    v = min(max(v_mps, 0.0), cfg.max_speed_mps)
    if v > prev_v_mps:
        v = min(v, prev_v_mps + cfg.max_accel_mps2 * dt_s)
    w = min(max(w_rps, -cfg.max_yaw_rate_rps), cfg.max_yaw_rate_rps)
    return v, w


def integrate(pose: Pose2D, v_mps: float, w_rps: float, dt_s: float) -> Pose2D:
    """Exact unicycle motion over ``dt_s`` at constant (v, omega) (arc, or straight line when omega = 0)."""
    if abs(w_rps) < 1e-9:
        return Pose2D(
            pose.x_m + v_mps * dt_s * math.cos(pose.yaw_rad),
            pose.y_m + v_mps * dt_s * math.sin(pose.yaw_rad),
            pose.yaw_rad,
        )
    yaw1 = pose.yaw_rad + w_rps * dt_s
    r = v_mps / w_rps
    return Pose2D(
        pose.x_m + r * (math.sin(yaw1) - math.sin(pose.yaw_rad)),
        pose.y_m - r * (math.cos(yaw1) - math.cos(pose.yaw_rad)),
        wrap_angle(yaw1),
    )
