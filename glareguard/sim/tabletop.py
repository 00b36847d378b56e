"""Table-top scenes with transparent objects, for training DRM-Net only (not a navigation scene).

Issue 16's real frames are a D435 0.5-0.9 m above a table with glass bottles on it: the IR pattern
passes through a bottle, so its depth reads the cloth behind it a few centimetres too far, or is a
hole. The navigation scenes never show that at close range. A table-top scene is a small room with one
table (a blue mottled cloth, a white sheet or wood) carrying standing glass bottles (hollow glass
cylinders), lying square bottles (thin glass boxes) and a few opaque things; the camera circles the
table on a hand-held arc, looking down at the objects.

``tabletop_poses`` gives ``T_world_camera`` per frame (not a robot base pose: the height and pitch
change along the arc).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from glareguard.camera import Intrinsics
from glareguard.errors import InputError
from glareguard.sim import materials as M
from glareguard.sim.scene import Scene
from glareguard.sim.scenes import SceneBuilder

TABLETOP = "tabletop"
TABLE_TOP_Z_M = 0.74
_TABLE_HALF_M = (0.7, 0.5)  # half extent in x, y
_OBJECT_HALF_M = 0.25  # objects stand within this of the table's centre
# The real frames' RGB-aligned D435 stream (fx 921 px at 1280 x 720), at the simulator's 848 x 480: a
# 69 degree field of view, narrower than the depth stream's 89 degrees the navigation scenes use.
TABLETOP_INTRINSICS = Intrinsics(
    width=848, height=480, fx=610.0, fy=610.0, cx=424.0, cy=240.0, depth_scale=1000.0
)


def make_tabletop_scene(seed: int) -> Scene:
    """A table-top scene drawn from ``seed``; same seed, same scene."""
    if seed < 0:
        raise InputError(f"seed must be >= 0, got {seed}")
    rng = np.random.default_rng([seed, 7301])
    wx, dy = 5.0, 5.0
    b = SceneBuilder(wx, dy, 2.7)
    cx, cy = wx / 2, dy / 2
    hx, hy = _TABLE_HALF_M
    top = TABLE_TOP_Z_M
    cloth = int(rng.choice([M.CLOTH_BLUE, M.CLOTH_WHITE, M.WOOD]))
    b.box([cx - hx, cy - hy, 0.0, cx + hx, cy + hy, top], cloth)
    taken: list[tuple[float, float, float]] = []

    def spot(r: float) -> tuple[float, float] | None:
        for _ in range(50):
            x = cx + float(rng.uniform(-_OBJECT_HALF_M, _OBJECT_HALF_M))
            y = cy + float(rng.uniform(-_OBJECT_HALF_M, _OBJECT_HALF_M))
            if all((x - a) ** 2 + (y - c) ** 2 > (r + rr + 0.02) ** 2 for a, c, rr in taken):
                taken.append((x, y, r))
                return x, y
        return None

    for _ in range(int(rng.integers(2, 6))):  # standing bottles and jars
        r = float(rng.uniform(0.022, 0.045))
        p = spot(r)
        if p is not None:
            b.glass_cyl.append([p[0], p[1], r, top, top + float(rng.uniform(0.08, 0.22))])
    for _ in range(int(rng.integers(0, 3))):  # square bottles lying on their side
        length, width, height = rng.uniform(0.14, 0.24), rng.uniform(0.055, 0.09), rng.uniform(0.045, 0.07)
        sx, sy = (length, width) if rng.random() < 0.5 else (width, length)
        p = spot(0.5 * float(max(sx, sy)))
        if p is not None:
            b.glass.append([p[0] - sx / 2, p[1] - sy / 2, top, p[0] + sx / 2, p[1] + sy / 2, top + height])
    for _ in range(int(rng.integers(1, 4))):  # opaque things: cases, books, cans
        if rng.random() < 0.6:
            sx, sy, sz = rng.uniform(0.08, 0.22), rng.uniform(0.06, 0.16), rng.uniform(0.03, 0.08)
            p = spot(0.5 * float(max(sx, sy)))
            if p is not None:
                mat = int(rng.choice([M.FABRIC_DARK, M.WOOD, M.CARTON]))
                b.box([p[0] - sx / 2, p[1] - sy / 2, top, p[0] + sx / 2, p[1] + sy / 2, top + sz], mat)
        else:
            r = float(rng.uniform(0.025, 0.04))
            p = spot(r)
            if p is not None:
                b.cylinder(p[0], p[1], r, top, top + float(rng.uniform(0.08, 0.14)), M.METAL)
    b.light_grid(1.2, rng)
    if rng.random() < 0.5:
        b.window("ymax", 1.0, 4.0, 0.9, 2.2)
    sun = [0.3, 0.8, 0.5]
    return b.build(TABLETOP, seed, M.FLOOR_TILE, sun, (cx, cy - hy - 0.6))


def tabletop_poses(scene: Scene, frames: int, seed: int, fps: float = 30.0) -> npt.NDArray[np.float64]:
    """``T_world_camera`` (frames, 4, 4): a slow arc around the table, the camera aimed at its centre.

    Horizontal distance 0.35-0.6 m from the table's centre, 0.35-0.55 m above its top, about 0.1 m/s
    along the arc, with a small sway of the aim point, as a hand-held or arm-mounted camera moves.
    """
    if frames < 1:
        raise InputError(f"frames must be >= 1, got {frames}")
    if scene.category != TABLETOP:
        raise InputError(f"tabletop_poses needs a {TABLETOP!r} scene, got {scene.category!r}")
    rng = np.random.default_rng([seed, 7302])
    xmin, ymin, xmax, ymax = scene.bounds_xy_m
    cx, cy = (xmin + xmax) / 2, (ymin + ymax) / 2
    rho = float(rng.uniform(0.35, 0.6))
    height = float(rng.uniform(0.35, 0.55))
    phi0 = float(rng.uniform(0, 2 * np.pi))
    rate = float(rng.choice([-1.0, 1.0])) * 0.1 / rho  # rad/s for ~0.1 m/s along the arc
    sway = rng.uniform(0, 2 * np.pi, 2)
    out = np.empty((frames, 4, 4))
    for i in range(frames):
        t = i / fps
        phi = phi0 + rate * t
        eye = np.array([cx + rho * np.cos(phi), cy + rho * np.sin(phi), TABLE_TOP_Z_M + height])
        aim = np.array(
            [
                cx + 0.08 * np.sin(0.7 * t + sway[0]),
                cy + 0.08 * np.sin(0.5 * t + sway[1]),
                TABLE_TOP_Z_M + 0.03,
            ]
        )
        z = aim - eye
        z /= np.linalg.norm(z)
        x = np.cross(z, np.array([0.0, 0.0, 1.0]))
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        out[i] = np.eye(4)
        out[i, :3, 0], out[i, :3, 1], out[i, :3, 2], out[i, :3, 3] = x, y, z, eye
    return out
