"""Collision-free robot trajectories through a scene: straight legs between free waypoints.

The robot drives at ``speed_m_s`` towards a waypoint whose connecting segment keeps ``clearance_m``
from every solid (glass included), turning on the spot (at most ``yaw_rate_rad_s``) when the heading
error is large, and slowly while driving. Poses are sampled at ``fps``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from glareguard.errors import InputError
from glareguard.sim.scene import Scene


@dataclass(frozen=True)
class Trajectory:
    """``timestamps_s`` float64 (N,); ``poses`` float64 (N, 3) robot base ``x_m, y_m, yaw_rad``."""

    timestamps_s: npt.NDArray[np.float64]
    poses: npt.NDArray[np.float64]

    def __len__(self) -> int:
        return int(self.poses.shape[0])


def segment_free(
    scene: Scene, a: tuple[float, float], b: tuple[float, float], clearance_m: float, step_m: float = 0.1
) -> bool:
    """True when every point of the segment a-b keeps ``clearance_m`` from the geometry."""
    length = float(np.hypot(b[0] - a[0], b[1] - a[1]))
    n = max(int(np.ceil(length / step_m)), 1)
    for t in np.linspace(0.0, 1.0, n + 1):
        if scene.collides(a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), clearance_m):
            return False
    return True


def _wrap(a: float) -> float:
    return float((a + np.pi) % (2 * np.pi) - np.pi)


def make_trajectory(
    scene: Scene,
    n_frames: int,
    seed: int = 0,
    fps: float = 30.0,
    speed_m_s: float = 0.5,
    yaw_rate_rad_s: float = 0.8,
    clearance_m: float = 0.35,
) -> Trajectory:
    """A collision-free trajectory of ``n_frames`` poses through ``scene``, deterministic in ``seed``."""
    if n_frames < 1:
        raise InputError(f"n_frames must be >= 1, got {n_frames}")
    if fps <= 0 or speed_m_s <= 0 or yaw_rate_rad_s <= 0 or clearance_m < 0:
        raise InputError("fps, speed_m_s and yaw_rate_rad_s must be positive and clearance_m >= 0")
    rng = np.random.default_rng([seed, 7])
    x, y = scene.start_xy_m
    if scene.collides(x, y, clearance_m):
        x, y = scene.free_space_sampler(rng, clearance_m)
    dt = 1.0 / fps
    xmin, ymin, xmax, ymax = scene.bounds_xy_m
    # Start looking along the long axis of the room.
    yaw = 0.0 if (xmax - xmin) >= (ymax - ymin) else np.pi / 2
    if x > 0.5 * (xmin + xmax) and (xmax - xmin) >= (ymax - ymin):
        yaw = np.pi
    poses = np.zeros((n_frames, 3))
    goal: tuple[float, float] | None = None
    for i in range(n_frames):
        poses[i] = (x, y, yaw)
        if goal is None or np.hypot(goal[0] - x, goal[1] - y) < 0.1:
            goal = _pick_goal(scene, (x, y), yaw, rng, clearance_m)
        heading = float(np.arctan2(goal[1] - y, goal[0] - x))
        err = _wrap(heading - yaw)
        max_turn = yaw_rate_rad_s * dt
        yaw = _wrap(yaw + float(np.clip(err, -max_turn, max_turn)))
        if abs(err) < 0.35:
            dist = min(speed_m_s * dt, float(np.hypot(goal[0] - x, goal[1] - y)))
            nx, ny = x + dist * np.cos(heading), y + dist * np.sin(heading)
            if not scene.collides(nx, ny, clearance_m):
                x, y = float(nx), float(ny)
            else:
                goal = None
    return Trajectory(timestamps_s=np.arange(n_frames, dtype=np.float64) * dt, poses=poses)


def _pick_goal(
    scene: Scene, here: tuple[float, float], yaw: float, rng: np.random.Generator, clearance_m: float
) -> tuple[float, float]:
    """A reachable free waypoint 1.5-8 m away, preferring ones roughly ahead (less turning on the spot)."""
    best: tuple[float, float] | None = None
    best_score = -np.inf
    for _ in range(40):
        cand = scene.free_space_sampler(rng, clearance_m)
        d = float(np.hypot(cand[0] - here[0], cand[1] - here[1]))
        if not 1.5 <= d <= 8.0:
            continue
        if not segment_free(scene, here, cand, clearance_m):
            continue
        ahead = np.cos(_wrap(float(np.arctan2(cand[1] - here[1], cand[0] - here[0])) - yaw))
        score = d * 0.3 + ahead + rng.uniform(0.0, 0.8)
        if score > best_score:
            best, best_score = cand, score
    if best is None:
        # Cornered: any free point reachable in a straight line, else turn round in place.
        for _ in range(200):
            cand = scene.free_space_sampler(rng, clearance_m)
            if segment_free(scene, here, cand, clearance_m):
                return cand
        return (here[0] - np.cos(yaw) * 0.05, here[1] - np.sin(yaw) * 0.05)
    return best
