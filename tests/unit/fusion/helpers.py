"""Tiny cameras and poses for the fusion tests (16 x 12 pixels, small grids: fast, hand-checkable)."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from glareguard.camera import Intrinsics
from glareguard.services.fusion.engine import CostmapEngine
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


def floor_ahead_pose() -> npt.NDArray[np.float64]:
    """A camera 0.5 m up at the origin, pitched down so that its central ray meets the floor 2 m ahead
    (world +x)."""
    t = level_pose(0.0, 0.0, 0.5)
    pitch = -math.atan2(0.5, 2.0)
    c, s = math.cos(pitch), math.sin(pitch)
    t[:3, :3] = t[:3, :3] @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]], float)
    return t


def p_on_axis(engine: CostmapEngine, x_m: float, p: npt.NDArray[np.float32]) -> float:
    """p (from one of ``engine``'s snapshots) of the cell at world (x_m, 0)."""
    ox, oy = engine.grid.origin_xy_m
    res = engine.grid.resolution_m
    return float(p[math.floor((0.0 - oy) / res), math.floor((x_m - ox) / res)])


def kernels_agree_and_differ_from(
    cfg: FusionSettings,
    plain: FusionSettings,
    method: str,
    frames: list[tuple[npt.NDArray[np.float32], npt.NDArray[np.float32], npt.NDArray[np.float64]]],
) -> bool:
    """Run ``frames`` through the numba and numpy engines of ``cfg`` (asserting identical maps after
    every frame) and a numba engine of ``plain``; True when ``cfg``'s maps ever differ from ``plain``'s."""
    a = CostmapEngine(cfg, TINY, method=method, backend="numba")  # type: ignore[arg-type]
    b = CostmapEngine(cfg, TINY, method=method, backend="numpy")  # type: ignore[arg-type]
    ref = CostmapEngine(plain, TINY, method=method)  # type: ignore[arg-type]
    differs = False
    for depth, rel, pose in frames:
        sa, sb, sp = a.update(depth, pose, rel), b.update(depth, pose, rel), ref.update(depth, pose, rel)
        np.testing.assert_array_equal(sa.occupancy_prob, sb.occupancy_prob)
        np.testing.assert_array_equal(sa.state, sb.state)
        differs |= not np.array_equal(sa.occupancy_prob, sp.occupancy_prob)
    return differs
