"""Tiny cameras and poses for the fusion tests (16 x 12 pixels, small grids: fast, hand-checkable)."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from glareguard.camera import Intrinsics
from glareguard.services.fusion.settings import FusionSettings
from glareguard.settings import load_settings

# Optical axis through the centre of pixel (u=8, v=6).
TINY = Intrinsics(width=16, height=12, fx=10.0, fy=10.0, cx=8.0, cy=6.0, depth_scale=1000.0)


def level_pose(x: float, y: float, z: float, yaw_rad: float = 0.0) -> npt.NDArray[np.float64]:
    """T_world_camera of a camera at (x, y, z) looking horizontally along ``yaw_rad`` (0 = world +x)."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    t = np.eye(4)
    # Columns: optical x (right), optical y (down), optical z (forward) in world coordinates.
    t[:3, 0] = [s, -c, 0.0]
    t[:3, 1] = [0.0, 0.0, -1.0]
    t[:3, 2] = [c, s, 0.0]
    t[:3, 3] = [x, y, z]
    return t


def small_settings(*overrides: str) -> FusionSettings:
    """6 x 6 m window at 0.1 m (60 x 60 cells), otherwise the paper's defaults."""
    return load_settings(FusionSettings, None, ["grid.size_m=6.0", "grid.resolution_m=0.1", *overrides])


def single_pixel(depth_m: float, u: int = 8, v: int = 6) -> npt.NDArray[np.float32]:
    """Depth image with one valid pixel."""
    d = np.zeros(TINY.shape, np.float32)
    d[v, u] = depth_m
    return d
