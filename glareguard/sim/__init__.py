"""Glare simulator: procedural indoor scenes, a D435-like ray-cast camera and glare corruption models."""

from glareguard.sim.corruption.profile import GLARE_LEVELS
from glareguard.sim.scene import Scene
from glareguard.sim.scenes import SCENES, make_scene
from glareguard.sim.simulator import SimFrame, Simulator, camera_pose

__all__ = ["GLARE_LEVELS", "SCENES", "Scene", "SimFrame", "Simulator", "camera_pose", "make_scene"]
