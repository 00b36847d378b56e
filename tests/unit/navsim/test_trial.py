"""Closed-loop trials in a hand-made empty room with scripted perceptions (no simulator)."""

import math

import numpy as np
import pytest

from glareguard.errors import InputError
from glareguard.navsim import metrics as nav
from glareguard.navsim.grid import GridFrame
from glareguard.navsim.robot import Pose2D
from glareguard.navsim.settings import NavSettings, SlowdownSettings
from glareguard.navsim.trial import CostmapView, TrialResult, run_trial

FRAME = GridFrame((0.0, 0.0), 0.05, (60, 120))  # 6 m x 3 m room


def room_collides(x: float, y: float, r: float) -> bool:
    return not (r <= x <= 6.0 - r and r <= y <= 3.0 - r)


def wall_collides(x: float, y: float, r: float) -> bool:
    # A true wall at x in [3.0, 3.1] the perception never reports.
    return room_collides(x, y, r) or (3.0 - r < x < 3.1 + r)


class Static:
    def __init__(self, costs: np.ndarray, degraded: bool = False) -> None:
        self.view = CostmapView(costs, FRAME, degraded)
        self.calls = 0

    def observe(self, pose: Pose2D) -> CostmapView:
        self.calls += 1
        return self.view

    def clear_costmap(self) -> None:
        self.cleared = getattr(self, "cleared", 0) + 1


START = Pose2D(0.5, 1.5, 0.0)
GOAL = (5.5, 1.5)


def test_free_room_reaches_goal_at_top_speed():
    s = NavSettings()
    res = run_trial(room_collides, START, GOAL, Static(np.zeros(FRAME.shape, np.uint8)), s, 5.0)
    assert res.outcome == "success" and res.success and not res.collision
    assert res.stops == 0
    # 4.75 m to the tolerance circle at <= 0.5 m/s: at least 9.5 s, and not much more with acceleration.
    assert 9.5 <= res.time_s <= 12.0
    assert res.distance_m == pytest.approx(4.75, abs=0.15)
    assert res.trajectory.shape[1] == 3


def test_unseen_wall_is_a_collision():
    res = run_trial(wall_collides, START, GOAL, Static(np.zeros(FRAME.shape, np.uint8)), NavSettings(), 5.0)
    assert res.outcome == "collision"
    assert res.trajectory[-1, 0] == pytest.approx(3.0 - 0.2, abs=0.06)


def test_phantom_lethal_cell_ahead_stops_once_and_is_bypassed():
    costs = np.zeros(FRAME.shape, np.uint8)

    class Phantom:
        """A lethal cell 0.4 m ahead appears once the robot has driven 1 m, then stays."""

        def __init__(self) -> None:
            self.costs = costs.copy()
            self.placed = False

        def observe(self, pose: Pose2D) -> CostmapView:
            if not self.placed and pose.x_m >= 1.5:
                r, c = FRAME.cell_of(pose.x_m + 0.4, pose.y_m)
                self.costs[r, c] = 254
                self.costs[r - 4 : r + 5, c - 4 : c + 5] = np.maximum(
                    self.costs[r - 4 : r + 5, c - 4 : c + 5], 253
                )
                self.costs[r, c] = 254
                self.placed = True
            return CostmapView(self.costs, FRAME)

        def clear_costmap(self) -> None:
            pass

    res = run_trial(room_collides, START, GOAL, Phantom(), NavSettings(), 5.0)
    assert res.success
    assert res.stops == 1
    assert res.distance_m > 4.75  # went around it


def test_timeout_when_no_path_exists():
    costs = np.zeros(FRAME.shape, np.uint8)
    costs[:, 60:62] = 254  # a wall across the room in the map only
    s = NavSettings(time_limit_factor=1.5, time_limit_extra_s=0.0)
    static = Static(costs)
    res = run_trial(room_collides, START, GOAL, static, s, 2.0)
    assert res.outcome == "timeout"
    # Nav2's clear-costmap recovery at the first failure and then every 5 s: t = 0 only within 6 s.
    assert res.clears == 2 and static.cleared == 2
    assert res.time_s == pytest.approx(1.5 * 2.0 / 0.5, abs=0.21)
    assert res.plan_failures >= 1


def test_slowdown_pauses_then_caps_speed():
    s = NavSettings(slowdown=SlowdownSettings(slow_speed_mps=0.15, pause_s=2.0, sweep_deg=20.0))
    res = run_trial(
        room_collides, START, GOAL, Static(np.zeros(FRAME.shape, np.uint8), degraded=True), s, 5.0
    )
    assert res.success
    assert res.pause_time_s == pytest.approx(2.0, abs=1e-6)
    assert res.degraded_time_s == pytest.approx(res.time_s, abs=0.21)
    speeds = np.hypot(np.diff(res.trajectory[:, 0]), np.diff(res.trajectory[:, 1])) / s.dt_s
    assert speeds.max() <= 0.15 + 1e-6
    assert res.time_s >= 2.0 + 4.75 / 0.15
    # Without the policy the trigger is ignored.
    off = NavSettings(slowdown=SlowdownSettings(enabled=False))
    res_off = run_trial(
        room_collides, START, GOAL, Static(np.zeros(FRAME.shape, np.uint8), degraded=True), off, 5.0
    )
    assert res_off.pause_time_s == 0.0 and res_off.time_s < 12.0
    # ... but its time on is still counted, apart from the policy's slow-down time.
    assert res_off.degraded_time_s == 0.0 and res_off.trigger_time_s == pytest.approx(res_off.time_s)
    assert res.trigger_time_s == pytest.approx(res.degraded_time_s)
    quiet = run_trial(room_collides, START, GOAL, Static(np.zeros(FRAME.shape, np.uint8)), s, 5.0)
    assert quiet.trigger_time_s == 0.0 and quiet.degraded_time_s == 0.0


def test_bad_inputs():
    static = Static(np.zeros(FRAME.shape, np.uint8))
    with pytest.raises(InputError):
        run_trial(room_collides, Pose2D(0.05, 1.5, 0.0), GOAL, static, NavSettings(), 5.0)
    with pytest.raises(InputError):
        run_trial(room_collides, START, GOAL, static, NavSettings(), 0.0)
    with pytest.raises(InputError):
        run_trial(room_collides, START, GOAL, static, NavSettings(), math.inf)


def _trial(outcome: str, dist: float, opt: float, stops: int, t: float = 10.0) -> TrialResult:
    return TrialResult(outcome, t, dist, opt, stops, 1, 0, 0, 0.0, 0.0, np.zeros((0, 3)))  # type: ignore[arg-type]


def test_nav_metrics_hand_computed():
    a = [_trial("success", 10.0, 8.0, 1), _trial("collision", 5.0, 8.0, 2), _trial("success", 8.0, 8.0, 0)]
    b = [_trial("success", 9.0, 8.0, 0), _trial("success", 8.0, 8.0, 0), _trial("timeout", 3.0, 8.0, 4)]
    assert nav.stops_per_10m(a) == pytest.approx(10.0 * 3 / 23.0)
    assert nav.success_rate(a) == pytest.approx(200.0 / 3)
    assert nav.collisions(a) == 1
    assert nav.path_length_ratio(a[0]) == pytest.approx(1.25)
    assert nav.is_detour(a[0]) and not nav.is_detour(a[2])
    pairs = nav.paired(a, b)
    assert len(pairs) == 1 and pairs[0] == (a[0], b[0])
    assert nav.mean_std([1.0, 3.0]) == pytest.approx((2.0, math.sqrt(2.0)))
    assert nav.mean_std([2.0]) == (2.0, 0.0)
    assert math.isnan(nav.stops_per_10m([_trial("timeout", 0.0, 1.0, 0)]))
    with pytest.raises(ValueError):
        nav.paired(a, b[:2])


class ViewAnchoredPhantom:
    """A lethal cell always 0.35 m ahead of the robot (a blob that moves with the view) until the
    costmap has been cleared ``persist_clears`` times: the emergency stop holds the robot in place."""

    def __init__(self, persist_clears: int) -> None:
        self.persist_clears = persist_clears
        self.cleared = 0

    def observe(self, pose: Pose2D) -> CostmapView:
        costs = np.zeros(FRAME.shape, np.uint8)
        if self.cleared < self.persist_clears:
            r, c = FRAME.cell_of(
                pose.x_m + 0.35 * math.cos(pose.yaw_rad), pose.y_m + 0.35 * math.sin(pose.yaw_rad)
            )
            costs[r, c] = 254
        return CostmapView(costs, FRAME)

    def clear_costmap(self) -> None:
        self.cleared += 1


def test_progress_checker_clears_a_phantom_that_holds_the_robot():
    res = run_trial(room_collides, START, GOAL, ViewAnchoredPhantom(1), NavSettings(), 5.0)
    assert res.success
    assert res.recoveries == 1 and res.clears == 1 and res.stops == 1
    # Held ~10 s by the stop, a 1.57 rad spin, then the drive: later than a free run (<= 12 s).
    assert res.time_s > 20.0


def test_progress_checker_off_leaves_the_robot_stuck():
    s = NavSettings.model_validate({"recovery": {"progress_timeout_s": 0.0}})
    res = run_trial(room_collides, START, GOAL, ViewAnchoredPhantom(1), s, 5.0)
    assert res.outcome == "timeout" and res.recoveries == 0
    assert res.distance_m < 0.5


def test_recoveries_run_nav2_round_robin_and_back_up():
    # The phantom survives every clear: spin, wait, back up, spin, ... each after 10 s without progress.
    res = run_trial(room_collides, START, GOAL, ViewAnchoredPhantom(100), NavSettings(), 5.0)
    assert res.outcome == "timeout"
    assert res.recoveries >= 3
    # The back-up moved the robot against its heading at least once.
    xy, yaw = res.trajectory[:, :2], res.trajectory[:, 2]
    step = np.diff(xy, axis=0)
    along = step[:, 0] * np.cos(yaw[:-1]) + step[:, 1] * np.sin(yaw[:-1])
    assert along.min() < -0.01
