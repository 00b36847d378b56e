"""Procedural scenes for the paper's three optical categories, drawn from a seed.

``corridor``  reflective-floor corridor: polished epoxy, a line of overhead LEDs (multipath, highlights)
``glass``     glass-wall lobby with an automatic sliding door (IR passes through, partial reflections)
``window``    glossy-tile room under window light (sun patches saturate the IR camera)

Each layout is a closed room with walls, doors, pillars, boxes and furniture; the same seed always gives
the same scene.
"""

from __future__ import annotations

import numpy as np

from glareguard.errors import InputError
from glareguard.sim import materials as M
from glareguard.sim.scene import Scene

SCENES: tuple[str, ...] = ("corridor", "glass", "window")

_WALL_T = 0.2


class SceneBuilder:
    """Walls, then boxes, cylinders, panes, lights and windows added one by one, then ``build``."""

    def __init__(self, width_x: float, depth_y: float, ceiling: float) -> None:
        self.wx, self.dy, self.ceil = width_x, depth_y, ceiling
        self.boxes: list[list[float]] = []
        self.box_mat: list[int] = []
        self.cyl: list[list[float]] = []
        self.cyl_mat: list[int] = []
        self.glass: list[list[float]] = []
        self.glass_cyl: list[list[float]] = []
        self.lights: list[list[float]] = []
        self.windows: list[list[float]] = []
        t, c = _WALL_T, ceiling
        self.box([-t, -t, 0, width_x + t, 0, c], M.WALL)  # y = 0 wall
        self.box([-t, depth_y, 0, width_x + t, depth_y + t, c], M.WALL)  # y = max wall
        self.box([-t, 0, 0, 0, depth_y, c], M.WALL_ACCENT)  # x = 0 wall
        self.box([width_x, 0, 0, width_x + t, depth_y, c], M.WALL)  # x = max wall

    def box(self, b: list[float], mat: int) -> None:
        self.boxes.append([float(v) for v in b])
        self.box_mat.append(mat)

    def cylinder(self, cx: float, cy: float, r: float, z0: float, z1: float, mat: int) -> None:
        self.cyl.append([cx, cy, r, z0, z1])
        self.cyl_mat.append(mat)

    def window(self, wall: str, u0: float, u1: float, z0: float, z1: float) -> None:
        """A window opening on a wall, drawn as an emissive panel 5 mm in front of it."""
        e = 0.005
        if wall == "ymax":
            self.windows.append([u0, self.dy - e, z0, u1, self.dy, z1])
        elif wall == "ymin":
            self.windows.append([u0, 0.0, z0, u1, e, z1])
        elif wall == "xmax":
            self.windows.append([self.wx - e, u0, z0, self.wx, u1, z1])
        else:
            self.windows.append([0.0, u0, z0, e, u1, z1])

    def free_of(self, x0: float, y0: float, x1: float, y1: float, margin: float) -> bool:
        for b in self.boxes[4:]:
            if x0 - margin < b[3] and x1 + margin > b[0] and y0 - margin < b[4] and y1 + margin > b[1]:
                return False
        for cx, cy, r, _, _ in self.cyl:
            if x0 - margin - r < cx < x1 + margin + r and y0 - margin - r < cy < y1 + margin + r:
                return False
        for g in self.glass:
            if x0 - margin < g[3] and x1 + margin > g[0] and y0 - margin < g[4] and y1 + margin > g[1]:
                return False
        return True

    def light_grid(self, step: float, rng: np.random.Generator) -> None:
        off = float(rng.uniform(0.3, step - 0.3))
        for x in np.arange(off, self.wx, step):
            for y in np.arange(step / 2, self.dy, step):
                self.lights.append([float(x), float(y), self.ceil - 0.02])

    def build(
        self, category: str, seed: int, floor: int, sun_dir: list[float], start: tuple[float, float]
    ) -> Scene:
        s = np.asarray(sun_dir, dtype=np.float64)
        s /= np.linalg.norm(s)

        def arr(rows: list[list[float]], width: int) -> np.ndarray:
            return np.asarray(rows, dtype=np.float64).reshape(-1, width)

        return Scene(
            category=category,
            seed=seed,
            bounds_xy_m=(0.0, 0.0, self.wx, self.dy),
            ceiling_z_m=self.ceil,
            floor_material=floor,
            boxes=arr(self.boxes, 6),
            box_material=np.asarray(self.box_mat, dtype=np.int32),
            cylinders=arr(self.cyl, 5),
            cylinder_material=np.asarray(self.cyl_mat, dtype=np.int32),
            glass=arr(self.glass, 6),
            glass_cylinders=arr(self.glass_cyl, 5),
            lights=arr(self.lights, 3),
            windows=arr(self.windows, 6),
            sun_dir=s,
            start_xy_m=start,
        )


def _scatter_clutter(
    b: SceneBuilder, rng: np.random.Generator, n: int, keep_clear: tuple[float, float, float, float] | None
) -> None:
    """Cartons, furniture and bins placed near walls or in the open, never inside ``keep_clear``."""
    placed, tries = 0, 0
    while placed < n and tries < 400:
        tries += 1
        kind = rng.choice(["carton", "bench", "bin", "shelf", "table"])
        if kind == "carton":
            sx, sy, sz, mat = rng.uniform(0.3, 0.7), rng.uniform(0.3, 0.7), rng.uniform(0.25, 0.8), M.CARTON
        elif kind == "bench":
            sx, sy, sz, mat = rng.uniform(1.0, 1.6), 0.45, 0.45, M.WOOD
        elif kind == "shelf":
            sx, sy, sz, mat = rng.uniform(0.8, 1.4), 0.4, rng.uniform(1.2, 1.9), M.WOOD
        elif kind == "table":
            sx, sy, sz, mat = rng.uniform(0.7, 1.2), rng.uniform(0.6, 0.9), 0.74, M.FABRIC_DARK
        else:
            sx = sy = sz = 0.0
            mat = M.METAL
        if rng.random() < 0.5 and kind != "table":
            # Against a wall (along y).
            x0 = rng.uniform(0.2, b.wx - sx - 0.2)
            y0 = 0.02 if rng.random() < 0.5 else b.dy - sy - 0.02
        else:
            x0 = rng.uniform(0.3, b.wx - max(sx, 0.4) - 0.3)
            y0 = rng.uniform(0.3, b.dy - max(sy, 0.4) - 0.3)
        if kind == "bin":
            r = float(rng.uniform(0.12, 0.25))
            cx, cy = x0 + r, y0 + r
            if keep_clear is not None and _overlaps(cx - r, cy - r, cx + r, cy + r, keep_clear):
                continue
            if not b.free_of(cx - r, cy - r, cx + r, cy + r, 0.15):
                continue
            b.cylinder(cx, cy, r, 0.0, float(rng.uniform(0.5, 1.1)), mat if rng.random() < 0.5 else M.PLANT)
            placed += 1
            continue
        x1, y1 = x0 + sx, y0 + sy
        if keep_clear is not None and _overlaps(x0, y0, x1, y1, keep_clear):
            continue
        if not b.free_of(x0, y0, x1, y1, 0.15):
            continue
        b.box([x0, y0, 0.0, x1, y1, sz], mat)
        placed += 1


def _overlaps(x0: float, y0: float, x1: float, y1: float, r: tuple[float, float, float, float]) -> bool:
    return x0 < r[2] and x1 > r[0] and y0 < r[3] and y1 > r[1]


def _corridor(seed: int, rng: np.random.Generator) -> Scene:
    length, width, ceil = rng.uniform(18.0, 26.0), rng.uniform(2.6, 3.4), rng.uniform(2.7, 3.0)
    b = SceneBuilder(length, width, ceil)
    # Doors recessed in both walls, protruding 4 cm (frames are what the camera sees).
    for wall_y, sign in ((0.0, 1.0), (width, -1.0)):
        x = float(rng.uniform(1.0, 3.0))
        while x < length - 1.5:
            dw = float(rng.uniform(0.85, 1.0))
            y0, y1 = sorted((wall_y, wall_y + sign * 0.04))
            b.box([x, y0, 0.0, x + dw, y1, 2.1], M.DOOR)
            x += dw + float(rng.uniform(2.5, 5.0))
    # Pillars every ~6 m on alternating walls.
    x = float(rng.uniform(3.0, 6.0))
    side = 0
    while x < length - 1.0:
        py = (0.0, 0.3) if side == 0 else (width - 0.3, width)
        if b.free_of(x, py[0], x + 0.45, py[1], 0.05):
            b.box([x, py[0], 0.0, x + 0.45, py[1], ceil], M.PILLAR)
        side ^= 1
        x += float(rng.uniform(5.0, 7.0))
    lane = (0.0, width / 2 - 0.55, length, width / 2 + 0.55)
    _scatter_clutter(b, rng, int(rng.integers(5, 9)), keep_clear=lane)
    # One box in the lane now and then: a real obstacle the robot must pass.
    if rng.random() < 0.7:
        x0 = float(rng.uniform(6.0, length - 4.0))
        y0 = width / 2 - 0.3 + float(rng.uniform(-0.5, 0.5))
        b.box([x0, y0, 0.0, x0 + 0.5, y0 + 0.45, 0.6], M.CARTON)
    for xl in np.arange(float(rng.uniform(0.8, 1.6)), length, 2.0):
        b.lights.append([float(xl), width / 2, ceil - 0.02])
    b.window("xmax", width * 0.2, width * 0.8, 0.9, 2.3)
    return b.build("corridor", seed, M.FLOOR_EPOXY, [-0.8, 0.25, 0.55], (0.7, width / 2))


def _glass(seed: int, rng: np.random.Generator) -> Scene:
    wx, dy, ceil = rng.uniform(10.0, 13.0), rng.uniform(8.0, 10.0), rng.uniform(2.9, 3.4)
    b = SceneBuilder(wx, dy, ceil)
    yg = float(dy * rng.uniform(0.45, 0.6))
    gap0 = float(rng.uniform(2.0, wx - 3.5))
    gap1 = gap0 + 1.5
    t = 0.012
    # Glass partition with metal mullions every ~1.5 m, floor to ceiling, and an open sliding door.
    for x0, x1 in ((0.0, gap0), (gap1, wx)):
        b.glass.append([x0, yg - t / 2, 0.0, x1, yg + t / 2, ceil])
        for xm in np.arange(x0, x1 + 1e-6, 1.5):
            xm = float(min(max(xm, x0), x1 - 0.05))
            b.box([xm, yg - 0.03, 0.0, xm + 0.05, yg + 0.03, ceil], M.METAL)
    # Sliding door leaves, parked beside the opening just behind the partition line.
    b.glass.append([gap0 - 0.7, yg + 0.04, 0.0, gap0 + 0.05, yg + 0.04 + t, 2.3])
    b.glass.append([gap1 - 0.05, yg + 0.04, 0.0, gap1 + 0.7, yg + 0.04 + t, 2.3])
    b.box([gap0 - 0.05, yg - 0.06, 2.3, gap1 + 0.05, yg + 0.08, ceil], M.METAL)  # door header (above band)
    # A free-standing glass balustrade segment on one side.
    gx = float(rng.uniform(1.0, wx - 4.0))
    gy = float(rng.uniform(1.2, yg - 1.5))
    b.glass.append([gx, gy, 0.0, gx + 2.5, gy + t, 1.1])
    keep = (gap0 - 0.4, yg - 1.6, gap1 + 0.4, yg + 1.6)
    # Sofas (dark fabric) and tables.
    for _ in range(int(rng.integers(2, 4))):
        for _try in range(50):
            x0 = float(rng.uniform(0.3, wx - 2.3))
            y0 = float(rng.uniform(0.3, dy - 1.2))
            if not _overlaps(x0, y0, x0 + 1.8, y0 + 0.8, keep) and b.free_of(x0, y0, x0 + 1.8, y0 + 0.8, 0.5):
                b.box([x0, y0, 0.0, x0 + 1.8, y0 + 0.8, 0.8], M.FABRIC_DARK)
                break
    for _ in range(int(rng.integers(2, 5))):
        for _try in range(50):
            cx, cy, r = (
                float(rng.uniform(0.6, wx - 0.6)),
                float(rng.uniform(0.6, dy - 0.6)),
                float(rng.uniform(0.3, 0.5)),
            )
            if not _overlaps(cx - r, cy - r, cx + r, cy + r, keep) and b.free_of(
                cx - r, cy - r, cx + r, cy + r, 0.5
            ):
                b.cylinder(cx, cy, r, 0.0, 0.72, M.WOOD)
                break
    _scatter_clutter(b, rng, int(rng.integers(3, 6)), keep_clear=keep)
    b.light_grid(2.5, rng)
    # Side diffuse light through windows on the x = 0 wall (no direct sun in this category by default).
    for y0 in np.arange(0.8, dy - 1.5, 2.5):
        b.window("xmin", float(y0), float(y0) + 1.6, 0.8, 2.4)
    return b.build("glass", seed, M.FLOOR_TILE, [0.6, 0.3, 0.5], (gap0 + 0.75, yg - 2.5))


def _window(seed: int, rng: np.random.Generator) -> Scene:
    wx, dy, ceil = rng.uniform(8.0, 11.0), rng.uniform(7.0, 9.0), rng.uniform(2.8, 3.2)
    b = SceneBuilder(wx, dy, ceil)
    # Big windows along the y = max wall; the sun shines in through them.
    x = float(rng.uniform(0.4, 1.2))
    while x < wx - 1.2:
        w = float(rng.uniform(1.4, 2.4))
        b.window("ymax", x, min(x + w, wx - 0.3), 0.5, 2.5)
        x += w + float(rng.uniform(0.4, 0.9))
    # Pillars and furniture.
    for _ in range(int(rng.integers(1, 3))):
        for _try in range(50):
            px, py = float(rng.uniform(1.5, wx - 2.0)), float(rng.uniform(1.5, dy - 2.0))
            if b.free_of(px, py, px + 0.4, py + 0.4, 1.0):
                b.box([px, py, 0.0, px + 0.4, py + 0.4, ceil], M.PILLAR)
                break
    _scatter_clutter(b, rng, int(rng.integers(6, 10)), keep_clear=None)
    b.light_grid(2.5, rng)
    elev = np.deg2rad(rng.uniform(20.0, 38.0))
    az = np.deg2rad(rng.uniform(60.0, 120.0))  # towards +y, i.e. out through the windows
    sun = [float(np.cos(elev) * np.cos(az)), float(np.cos(elev) * np.sin(az)), float(np.sin(elev))]
    return b.build("window", seed, M.FLOOR_TILE, sun, (wx / 2, 1.0))


def make_scene(category: str, seed: int) -> Scene:
    """Build the scene of ``category`` (one of ``SCENES``) from ``seed``; same seed, same scene."""
    if category not in SCENES:
        raise InputError(f"unknown scene {category!r}; choose one of {', '.join(SCENES)}")
    if seed < 0:
        raise InputError(f"seed must be >= 0, got {seed}")
    rng = np.random.default_rng([seed, SCENES.index(category)])
    builders = {"corridor": _corridor, "glass": _glass, "window": _window}
    scene = builders[category](seed, rng)
    # The start pose must be free; nudge it along x if clutter landed there.
    sx, sy = scene.start_xy_m
    if scene.collides(sx, sy, 0.35):
        sx, sy = scene.free_space_sampler(np.random.default_rng(seed), 0.35)
        object.__setattr__(scene, "start_xy_m", (sx, sy))
    return scene
