"""One closed-loop navigation trial: sense -> costmap -> plan -> follow -> move, until goal, crash or timeout.

Each step of ``dt_s``:

1. ``perception.observe(pose)`` renders the sensor at the robot's pose, runs the method under test and
   returns its inflated costmap and the fusion service's slow-down trigger;
2. goal reached (within the goal tolerance) ends the trial as a success;
3. the planner runs when there is no path, when the path ahead crosses a cell with cost >= 253, after an
   emergency stop, and every ``replan_period_s`` (Nav2's 1 Hz replanning); when no path exists the
   costmap is cleared (Nav2's ClearEntireCostmap recovery, at most every ``min_interval_s``) and the
   robot spins in place to re-observe (Nav2's spin recovery);
   a progress checker (Nav2's SimpleProgressChecker) fails a robot that follows a path without moving
   ``progress_radius_m`` in ``progress_timeout_s``: the costmap is cleared and the next behaviour of
   Nav2's recovery round robin runs (spin, wait, back up), during which the controller is suspended;
4. the controller follows the path; with the slow-down policy enabled the trigger caps the speed and each
   rising edge starts a pause with a heading sweep (Discussion C);
5. the emergency stop zeroes forward speed when a lethal cell appears in the stop box ahead; each
   transition into the stopped state counts one emergency stop;
6. the robot moves; its footprint is checked against the true geometry (``collides``) at every 5 cm of
   motion: contact ends the trial as a collision;
7. after ``time_limit_s`` the trial ends as a timeout.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal, Protocol

import numpy as np
import numpy.typing as npt

from glareguard.errors import InputError
from glareguard.navsim.controller import follow, nearest_index
from glareguard.navsim.grid import GridFrame
from glareguard.navsim.planner import path_blocked, plan_path
from glareguard.navsim.robot import Pose2D, integrate, limit_command
from glareguard.navsim.safety import lethal_ahead
from glareguard.navsim.settings import NavSettings

Outcome = Literal["success", "collision", "timeout"]


@dataclass(frozen=True)
class CostmapView:
    """What the navigation stack gets from perception each step."""

    costs: npt.NDArray[np.uint8]
    frame: GridFrame
    degraded: bool = False


class Perception(Protocol):
    """Sensor + method under test: turns the robot's pose into an updated costmap."""

    def observe(self, pose: Pose2D) -> CostmapView:
        """Render the sensor at ``pose``, update the costmap, return it."""
        ...

    def clear_costmap(self) -> None:
        """Forget the navigation costmap (Nav2 ClearEntireCostmap recovery)."""
        ...


@dataclass
class TrialResult:
    """Outcome and counters of one trial; ``trajectory`` is (K, 3) float64 x, y, yaw per step."""

    outcome: Outcome
    time_s: float
    distance_m: float
    optimal_length_m: float
    stops: int
    replans: int
    plan_failures: int
    clears: int
    degraded_time_s: float
    pause_time_s: float
    trajectory: npt.NDArray[np.float64] = field(repr=False)
    recoveries: int = 0
    # Time the fusion service's trigger was on, whether or not the policy acted on it (``degraded_time_s``
    # counts only the time the policy slowed the robot down): a clean drive must keep it at 0.
    trigger_time_s: float = 0.0

    @property
    def success(self) -> bool:
        """Reached the goal without touching anything within the time limit."""
        return self.outcome == "success"

    @property
    def collision(self) -> bool:
        """The footprint touched the true geometry."""
        return self.outcome == "collision"


RECOVERY_BEHAVIOURS: tuple[str, ...] = ("spin", "wait", "backup")  # Nav2's round robin, in its order


def _sweep_offset(t_s: float, pause_s: float, sweep_rad: float) -> float:
    return 0.0 if pause_s <= 0.0 else sweep_rad * math.sin(2.0 * math.pi * min(t_s, pause_s) / pause_s)


def run_trial(
    collides: Callable[[float, float, float], bool],
    start: Pose2D,
    goal_xy_m: tuple[float, float],
    perception: Perception,
    settings: NavSettings,
    optimal_length_m: float,
    on_step: Callable[[int], None] | None = None,
) -> TrialResult:
    """Drive from ``start`` to ``goal_xy_m`` with ``perception`` in the loop; see the module docstring."""
    if optimal_length_m <= 0.0 or not math.isfinite(optimal_length_m):
        raise InputError(f"optimal_length_m must be positive and finite, got {optimal_length_m}")
    rob, pl, sd = settings.robot, settings.planner, settings.slowdown
    dt = settings.dt_s
    radius = rob.footprint_radius_m
    time_limit = settings.time_limit_s(optimal_length_m)
    if collides(start.x_m, start.y_m, radius):
        raise InputError(f"start pose {start} collides with the scene")

    pose = start
    traj: list[tuple[float, float, float]] = [(pose.x_m, pose.y_m, pose.yaw_rad)]
    t = distance = degraded_time = pause_time = trigger_time = 0.0
    stops = replans = failures = clears = 0
    last_clear_t = -math.inf
    path_cells: npt.NDArray[np.int64] | None = None
    path_xy: npt.NDArray[np.float64] | None = None
    path_index = 0
    last_plan_t = -math.inf
    force_replan = True
    prev_v = 0.0
    was_stopped = False
    prev_degraded = False
    pause_left = 0.0
    outcome: Outcome = "timeout"
    step = 0
    sweep_rad = math.radians(sd.sweep_deg)
    rec = settings.recovery
    recoveries = 0
    anchor_xy, anchor_t = (pose.x_m, pose.y_m), 0.0
    behaviour = ""  # the recovery behaviour running now ("" = none)
    behaviour_left_s = 0.0
    spin_w = 0.5 * rob.max_yaw_rate_rps

    while t < time_limit:
        view = perception.observe(pose)
        costs, frame = view.costs, view.frame
        if math.hypot(goal_xy_m[0] - pose.x_m, goal_xy_m[1] - pose.y_m) <= pl.goal_tolerance_m:
            outcome = "success"
            break

        if view.degraded:
            trigger_time += dt
        degraded = view.degraded and sd.enabled
        if degraded:
            degraded_time += dt
            if not prev_degraded:
                pause_left = sd.pause_s
        prev_degraded = degraded

        # Plan.
        if path_cells is not None and path_blocked(costs, path_cells, path_index):
            force_replan = True
        if force_replan or path_cells is None or t - last_plan_t >= pl.replan_period_s - 1e-9:
            s_rc, g_rc = frame.cell_of(pose.x_m, pose.y_m), frame.cell_of(*goal_xy_m)
            cells = None
            if frame.inside(*s_rc) and frame.inside(*g_rc):
                cells = plan_path(
                    costs,
                    s_rc,
                    g_rc,
                    pl,
                    escape_radius_cells=math.ceil(radius / frame.resolution_m) + 1,
                    goal_radius_cells=max(0, int(pl.goal_tolerance_m / frame.resolution_m) - 1),
                )
            replans += 1
            last_plan_t = t
            force_replan = False
            if cells is None:
                failures += 1
                path_cells = path_xy = None
                if rec.clear_on_plan_failure and t - last_clear_t >= rec.min_interval_s - 1e-9:
                    perception.clear_costmap()
                    clears += 1
                    last_clear_t = t
                    force_replan = True
            else:
                path_cells, path_xy, path_index = cells, frame.centres_of(cells), 0
                path_xy[-1] = goal_xy_m if len(cells) > 1 else path_xy[-1]

        # Progress checker: only while following a path and no recovery is running.
        moved_m = math.hypot(pose.x_m - anchor_xy[0], pose.y_m - anchor_xy[1])
        if path_xy is None or behaviour or moved_m >= rec.progress_radius_m:
            anchor_xy, anchor_t = (pose.x_m, pose.y_m), t
        elif rec.progress_timeout_s > 0.0 and t - anchor_t >= rec.progress_timeout_s - 1e-9:
            behaviour = RECOVERY_BEHAVIOURS[recoveries % len(RECOVERY_BEHAVIOURS)]
            behaviour_left_s = {
                "spin": rec.spin_rad / spin_w,
                "wait": rec.wait_s,
                "backup": rec.backup_m / rec.backup_speed_mps,
            }[behaviour]
            recoveries += 1
            perception.clear_costmap()
            clears += 1
            last_clear_t = t
            force_replan = True

        # Control.
        recovering = bool(behaviour)
        reverse = False
        if recovering:
            v_cmd, w_cmd = 0.0, 0.0
            if behaviour == "spin":
                w_cmd = spin_w
            elif behaviour == "backup":
                behind = Pose2D(pose.x_m, pose.y_m, pose.yaw_rad + math.pi)
                if lethal_ahead(costs, frame, behind, radius, settings.safety.stop_distance_m):
                    behaviour_left_s = 0.0  # Nav2's BackUp aborts on a collision ahead of its motion
                else:
                    reverse = True
            behaviour_left_s -= dt
            if behaviour_left_s <= 1e-9:
                behaviour = ""
                force_replan = True
        elif path_xy is None:
            v_cmd, w_cmd = 0.0, 0.5 * rob.max_yaw_rate_rps  # spin to re-observe
        else:
            path_index = nearest_index(path_xy, pose, path_index)
            cap = sd.slow_speed_mps if degraded else rob.max_speed_mps
            v_cmd, w_cmd = follow(
                path_xy, pose, path_index, goal_xy_m, cap, settings.controller, rob, costs, frame
            )
        if pause_left > 1e-9 and not recovering:
            elapsed = sd.pause_s - pause_left
            v_cmd = 0.0
            w_cmd = (
                _sweep_offset(elapsed + dt, sd.pause_s, sweep_rad)
                - _sweep_offset(elapsed, sd.pause_s, sweep_rad)
            ) / dt
            pause_left -= dt
            pause_time += dt

        # Emergency stop.
        stopped = False
        if v_cmd > 0.0 and lethal_ahead(costs, frame, pose, radius, settings.safety.stop_distance_m):
            v_cmd = 0.0
            stopped = True
            force_replan = True
            if not was_stopped:
                stops += 1
        was_stopped = stopped

        v, w = limit_command(v_cmd, w_cmd, prev_v, dt, rob)
        if reverse:
            v = -rec.backup_speed_mps
        prev_v = max(v, 0.0)

        # Move, checking contact every 5 cm.
        n_sub = max(1, math.ceil(abs(v) * dt / 0.05))
        crashed = False
        for _ in range(n_sub):
            nxt = integrate(pose, v, w, dt / n_sub)
            distance += math.hypot(nxt.x_m - pose.x_m, nxt.y_m - pose.y_m)
            pose = nxt
            if collides(pose.x_m, pose.y_m, radius):
                crashed = True
                break
        t += dt
        step += 1
        traj.append((pose.x_m, pose.y_m, pose.yaw_rad))
        if on_step is not None:
            on_step(step)
        if crashed:
            outcome = "collision"
            break

    return TrialResult(
        outcome=outcome,
        time_s=t,
        distance_m=distance,
        optimal_length_m=optimal_length_m,
        stops=stops,
        replans=replans,
        plan_failures=failures,
        clears=clears,
        degraded_time_s=degraded_time,
        pause_time_s=pause_time,
        trajectory=np.asarray(traj, dtype=np.float64),
        recoveries=recoveries,
        trigger_time_s=trigger_time,
    )
