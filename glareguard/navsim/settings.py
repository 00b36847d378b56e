"""Settings of the navigation simulator: robot, planner, controller, safety and the slow-down policy.

Defaults: a small differential-drive base (0.5 m/s top speed as in the assignment, 0.2 m footprint radius)
sensing and acting at 5 Hz. The fusion inflation's inscribed radius is set to the footprint radius by the
evaluation so that "cost >= 253" means "the footprint would touch an obstacle", as in Nav2.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, model_validator


class _Section(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class RobotSettings(_Section):
    """Differential drive: unicycle kinematics with speed and acceleration limits."""

    footprint_radius_m: float = Field(0.2, gt=0.0)
    max_speed_mps: float = Field(0.5, gt=0.0)
    max_yaw_rate_rps: float = Field(1.5, gt=0.0)
    max_accel_mps2: float = Field(1.0, gt=0.0)


class PlannerSettings(_Section):
    """NavFn-like grid search: 8-connected A* whose step cost grows with the inflated cost.

    Step cost per cell = length * (1 + cost_weight * cost / 252); cost >= 253 (inscribed/lethal) is
    blocked; unknown (255) is traversable at ``unknown_cost`` (Nav2 ``allow_unknown: true``).
    """

    cost_weight: float = Field(3.0, ge=0.0)
    unknown_cost: float = Field(40.0, ge=0.0, le=252.0)
    goal_tolerance_m: float = Field(0.25, gt=0.0)
    replan_period_s: float = Field(1.0, gt=0.0)


class ControllerSettings(_Section):
    """Pure pursuit on the planned path; rotate in place when the heading error is large."""

    lookahead_m: float = Field(0.6, gt=0.0)
    rotate_in_place_rad: float = Field(0.9, gt=0.0)
    heading_gain: float = Field(2.0, gt=0.0)


class SafetySettings(_Section):
    """Emergency stop: a lethal cell inside the footprint-wide box ``stop_distance_m`` ahead of the front edge."""

    stop_distance_m: float = Field(0.3, ge=0.0)


class RecoverySettings(_Section):
    """Nav2's recoveries: clear the costmap when planning fails, and a progress checker while driving.

    Plan failure: ClearEntireCostmap at most once every ``min_interval_s``, spinning in place to
    re-observe between clears. Progress (Nav2's SimpleProgressChecker, same defaults): a robot that
    has a path but has not moved ``progress_radius_m`` within ``progress_timeout_s`` (for example held
    by an emergency stop in front of a phantom obstacle) fails its controller; as Nav2's recovery
    behaviour tree does, the costmap is cleared and the next behaviour of the round robin runs: spin
    ``spin_rad``, wait ``wait_s``, back up ``backup_m`` at ``backup_speed_mps`` (stopped early when the
    costmap holds a lethal cell behind). ``progress_timeout_s`` = 0 turns the checker off.
    """

    clear_on_plan_failure: bool = True
    min_interval_s: float = Field(5.0, ge=0.0)
    progress_radius_m: float = Field(0.5, gt=0.0)
    progress_timeout_s: float = Field(10.0, ge=0.0)
    spin_rad: float = Field(1.57, gt=0.0)
    wait_s: float = Field(5.0, ge=0.0)
    backup_m: float = Field(0.3, ge=0.0)
    backup_speed_mps: float = Field(0.1, gt=0.0)


class SlowdownSettings(_Section):
    """Discussion C policy on the fusion service's slow-down trigger.

    While the trigger is on the speed is capped at ``slow_speed_mps``; each time it turns on the robot
    first pauses ``pause_s`` to re-observe, sweeping its heading by +-``sweep_deg`` so the camera gathers
    evidence from several viewpoints.
    """

    enabled: bool = True
    slow_speed_mps: float = Field(0.15, gt=0.0)
    pause_s: float = Field(2.0, ge=0.0)
    sweep_deg: float = Field(20.0, ge=0.0, le=90.0)


class NavSettings(_Section):
    """Everything one closed-loop trial needs besides the scene and the perception."""

    dt_s: float = Field(0.2, gt=0.0)
    # The D435 streams at 30 FPS (Table II) while the loop steps every dt_s; lambda is per camera frame.
    camera_fps: float = Field(30.0, gt=0.0)
    time_limit_factor: float = Field(2.5, gt=1.0)
    time_limit_extra_s: float = Field(15.0, ge=0.0)
    robot: RobotSettings = RobotSettings()
    planner: PlannerSettings = PlannerSettings()
    controller: ControllerSettings = ControllerSettings()
    safety: SafetySettings = SafetySettings()
    recovery: RecoverySettings = RecoverySettings()
    slowdown: SlowdownSettings = SlowdownSettings()

    @model_validator(mode="after")
    def _speeds(self) -> NavSettings:
        if self.slowdown.slow_speed_mps > self.robot.max_speed_mps:
            raise ValueError("slowdown.slow_speed_mps must not exceed robot.max_speed_mps")
        return self

    @property
    def camera_frames_per_step(self) -> int:
        """Camera frames in one step (round(camera_fps * dt_s), at least 1): 6 at 30 FPS and 0.2 s.

        The simulator renders one frame per step and the method fuses it this many times, so the
        forgetting factor lambda acts per camera frame as on the robot (sample and hold; see
        ``glareguard.evaluation.perception``).
        """
        return max(1, round(self.camera_fps * self.dt_s))

    def time_limit_s(self, optimal_length_m: float) -> float:
        """Wall of simulated time for a trial whose shortest path is ``optimal_length_m``."""
        return self.time_limit_factor * optimal_length_m / self.robot.max_speed_mps + self.time_limit_extra_s
