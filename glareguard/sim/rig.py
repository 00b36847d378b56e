"""A camera rig on a simulated robot: each camera's pose from the base pose, one simulator per camera.

Shared by the source service (``sim.rig_cameras``) and the closed-loop evaluation (``--cameras``), so
both put a rig camera at the same place and give it the same artifact sequence.
"""

from __future__ import annotations

import math
from typing import Protocol

from glareguard.camera import D435_848x480, Intrinsics
from glareguard.sim.corruption.profile import GlareProfile
from glareguard.sim.scene import Scene
from glareguard.sim.simulator import Simulator


class Mount(Protocol):
    """Where a camera sits on the robot base: x forward, y left (metres), yaw from x towards y (degrees)."""

    x_m: float
    y_m: float
    yaw_deg: float


def mount_base_pose(mount: Mount, x_m: float, y_m: float, yaw_rad: float) -> tuple[float, float, float]:
    """(x, y, yaw) of the base pose that puts a camera on ``mount`` where the rig has it.

    Feed it to ``Simulator.camera_pose``; a mount at the base looking forward returns the pose itself.
    """
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return (
        x_m + c * mount.x_m - s * mount.y_m,
        y_m + s * mount.x_m + c * mount.y_m,
        yaw_rad + math.radians(mount.yaw_deg),
    )


def rig_simulators(
    scene: Scene,
    glare: str,
    cameras: int,
    intrinsics: Intrinsics = D435_848x480,
    seed: int = 0,
    camera_height_m: float = 0.3,
    camera_pitch_deg: float = -10.0,
    profile: GlareProfile | None = None,
) -> list[Simulator]:
    """One simulator per camera, camera ``i`` seeded ``seed + i``.

    The glare artifacts evolve frame by frame per camera, so each camera's sequence is its own; the
    first camera's is the single camera's, seed for seed.
    """
    return [
        Simulator(
            scene,
            glare,
            intrinsics,
            seed=seed + i,
            camera_height_m=camera_height_m,
            camera_pitch_deg=camera_pitch_deg,
            profile=profile,
        )
        for i in range(cameras)
    ]
