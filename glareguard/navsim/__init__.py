"""Navigation simulator (pure): differential-drive robot, A* planner on Nav2 costs, pure-pursuit controller,
emergency stop, collision checks against the true geometry, slow-down policy, start-goal pairs."""

from glareguard.navsim.goals import StartGoal, make_start_goals, reference_costmap
from glareguard.navsim.grid import GridFrame
from glareguard.navsim.robot import Pose2D
from glareguard.navsim.settings import NavSettings
from glareguard.navsim.trial import CostmapView, Perception, TrialResult, run_trial

__all__ = [
    "CostmapView",
    "GridFrame",
    "NavSettings",
    "Perception",
    "Pose2D",
    "StartGoal",
    "TrialResult",
    "make_start_goals",
    "reference_costmap",
    "run_trial",
]
