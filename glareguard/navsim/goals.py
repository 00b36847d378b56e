"""Start-goal pairs per scene, fixed by a seed, and the reference costmap that gives their optimal paths.

A pair is drawn from the scene's free space (clearance = footprint radius + 0.25 m), kept when the goal is
between ``min_distance_m`` and ``max_distance_m`` away in a straight line and reachable on the reference
costmap (true geometry, Nav2 inflation with the footprint as inscribed radius). Its optimal path is the
planner's path on that map: what the robot would drive with a perfect sensor, the denominator of the
path-length ratio.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from glareguard.errors import InputError
from glareguard.navsim.grid import GridFrame
from glareguard.navsim.planner import path_length_m, plan_path
from glareguard.navsim.robot import Pose2D
from glareguard.navsim.settings import NavSettings
from glareguard.services.fusion.inflation import Inflater
from glareguard.services.fusion.settings import InflationSettings
from glareguard.sim.scene import Scene


@dataclass(frozen=True)
class StartGoal:
    """One navigation task: start pose, goal point and the optimal path on the reference costmap."""

    start: Pose2D
    goal_xy_m: tuple[float, float]
    optimal_path_xy_m: npt.NDArray[np.float64]

    @property
    def optimal_length_m(self) -> float:
        """Length of the optimal path (metres)."""
        return path_length_m(self.optimal_path_xy_m)


def inflation_for(settings: NavSettings, inflation_radius_m: float = 0.55) -> InflationSettings:
    """Nav2 inflation with the robot's footprint as inscribed radius (so cost >= 253 means contact)."""
    return InflationSettings(
        inflation_radius_m=max(inflation_radius_m, settings.robot.footprint_radius_m),
        inscribed_radius_m=settings.robot.footprint_radius_m,
    )


def reference_costmap(
    scene: Scene, settings: NavSettings, resolution_m: float = 0.05, inflation_radius_m: float = 0.55
) -> tuple[npt.NDArray[np.uint8], GridFrame]:
    """uint8 Nav2 costs of the true geometry (height band 0.1-2 m), fully known, and their grid frame."""
    occ, origin = scene.reference_occupancy(resolution_m=resolution_m)
    state = np.where(occ, 1, 0).astype(np.int8)
    costs = Inflater(resolution_m, inflation_for(settings, inflation_radius_m)).inflate(state)
    return costs, GridFrame(origin, resolution_m, (int(occ.shape[0]), int(occ.shape[1])))


def make_start_goals(
    scene: Scene,
    n: int,
    seed: int,
    settings: NavSettings,
    min_distance_m: float = 4.0,
    max_distance_m: float = 9.0,
    resolution_m: float = 0.05,
) -> list[StartGoal]:
    """``n`` start-goal pairs in ``scene``; the same (scene, seed) always gives the same pairs."""
    if n < 0:
        raise InputError(f"n must be >= 0, got {n}")
    if not 0.0 < min_distance_m < max_distance_m:
        raise InputError(f"need 0 < min_distance_m < max_distance_m, got {min_distance_m}, {max_distance_m}")
    costs, frame = reference_costmap(scene, settings, resolution_m)
    rng = np.random.default_rng([seed, 7919])
    clearance = settings.robot.footprint_radius_m + 0.25
    tol_cells = max(0, int(settings.planner.goal_tolerance_m / resolution_m) - 1)
    out: list[StartGoal] = []
    for _ in range(400 * max(n, 1)):
        if len(out) == n:
            break
        sx, sy = scene.free_space_sampler(rng, clearance)
        gx, gy = scene.free_space_sampler(rng, clearance)
        if not min_distance_m <= math.hypot(gx - sx, gy - sy) <= max_distance_m:
            continue
        s_rc, g_rc = frame.cell_of(sx, sy), frame.cell_of(gx, gy)
        if not (frame.inside(*s_rc) and frame.inside(*g_rc)):
            continue
        cells = plan_path(costs, s_rc, g_rc, settings.planner, goal_radius_cells=tol_cells)
        if cells is None:
            continue
        path = frame.centres_of(cells)
        path[0] = (sx, sy)
        k = min(len(path) - 1, 10)
        yaw = math.atan2(path[k, 1] - sy, path[k, 0] - sx)
        out.append(StartGoal(Pose2D(sx, sy, yaw), (gx, gy), path))
    if len(out) < n:
        raise InputError(
            f"scene {scene.category!r} seed {scene.seed}: found only {len(out)} of {n} start-goal pairs"
        )
    return out
