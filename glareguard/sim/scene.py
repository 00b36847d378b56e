"""The geometry of one simulated indoor scene: boxes, vertical cylinders, glass slabs and glass
cylinders, lights, windows.

Everything is axis-aligned in the world frame (z up, floor z = 0) so the ray caster can intersect it
analytically. Glass panes are thin boxes kept apart from the opaque boxes: they are solid obstacles for
the robot and the reference map, but the D435's IR pattern passes through them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from glareguard.errors import InputError


@dataclass(frozen=True, eq=False)
class Scene:
    """A closed room or corridor.

    Arrays (float64 unless noted):
      ``boxes`` (N, 6) ``[xmin, ymin, zmin, xmax, ymax, zmax]`` with ``box_material`` int32 (N,);
      ``cylinders`` (M, 5) ``[cx, cy, radius, zmin, zmax]`` with ``cylinder_material`` int32 (M,);
      ``glass`` (G, 6) glass panes as thin boxes;
      ``glass_cylinders`` (J, 5) ``[cx, cy, radius, zmin, zmax]`` hollow glass bottles and jars (default none);
      ``lights`` (L, 3) ceiling LED positions; ``windows`` (K, 6) window openings (emissive, part of a wall);
      ``sun_dir`` (3,) unit vector from a surface towards the sun (z > 0).
    """

    category: str
    seed: int
    bounds_xy_m: tuple[float, float, float, float]  # xmin, ymin, xmax, ymax of the walkable interior
    ceiling_z_m: float
    floor_material: int
    boxes: npt.NDArray[np.float64]
    box_material: npt.NDArray[np.int32]
    cylinders: npt.NDArray[np.float64]
    cylinder_material: npt.NDArray[np.int32]
    glass: npt.NDArray[np.float64]
    lights: npt.NDArray[np.float64]
    windows: npt.NDArray[np.float64]
    sun_dir: npt.NDArray[np.float64]
    start_xy_m: tuple[float, float] = (0.0, 0.0)
    glass_cylinders: npt.NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 5)))
    _occ_cache: dict[tuple[float, float, float], tuple[npt.NDArray[np.bool_], tuple[float, float]]] = field(
        default_factory=dict, repr=False
    )

    # ----------------------------------------------------------------------------------------------
    def reference_occupancy(
        self, resolution_m: float = 0.05, z_band_m: tuple[float, float] = (0.1, 2.0)
    ) -> tuple[npt.NDArray[np.bool_], tuple[float, float]]:
        """Occupancy of the true geometry in the height band, as a grid over the scene's outer bounds.

        Returns ``(occupied, origin_xy_m)``: ``occupied`` bool (rows, cols), row = y index, col = x index,
        cell (0, 0) has its outer corner at ``origin_xy_m``. A cell is occupied when any box, cylinder or
        glass pane whose z-extent overlaps the band covers the cell's centre, or the solid crosses the
        cell (thin panes are rasterised conservatively so a 1 cm pane still marks its cells).
        """
        if resolution_m <= 0:
            raise InputError(f"resolution_m must be positive, got {resolution_m}")
        z0, z1 = z_band_m
        if not z1 > z0:
            raise InputError(f"z_band_m must be (low, high) with high > low, got {z_band_m}")
        key = (float(resolution_m), float(z0), float(z1))
        if key in self._occ_cache:
            occ, origin = self._occ_cache[key]
            return occ.copy(), origin
        xmin, ymin, xmax, ymax = self.outer_bounds_xy_m()
        origin = (
            float(np.floor(xmin / resolution_m) * resolution_m),
            float(np.floor(ymin / resolution_m) * resolution_m),
        )
        cols = int(np.ceil((xmax - origin[0]) / resolution_m))
        rows = int(np.ceil((ymax - origin[1]) / resolution_m))
        occ = np.zeros((rows, cols), dtype=bool)

        def mark_rect(x0: float, y0: float, x1: float, y1: float) -> None:
            c0 = int(np.floor((x0 - origin[0]) / resolution_m))
            c1 = int(np.ceil((x1 - origin[0]) / resolution_m))
            r0 = int(np.floor((y0 - origin[1]) / resolution_m))
            r1 = int(np.ceil((y1 - origin[1]) / resolution_m))
            occ[max(r0, 0) : max(min(r1, rows), 0), max(c0, 0) : max(min(c1, cols), 0)] = True

        for solids in (self.boxes, self.glass):
            for b in solids:
                if b[5] > z0 and b[2] < z1:
                    mark_rect(b[0], b[1], b[3], b[4])
        cyls = self._all_cylinders()
        if len(cyls):
            yy, xx = np.mgrid[0:rows, 0:cols]
            xc = origin[0] + (xx + 0.5) * resolution_m
            yc = origin[1] + (yy + 0.5) * resolution_m
            half_diag = resolution_m * np.sqrt(0.5)
            for cx, cy, r, cz0, cz1 in cyls:
                if cz1 > z0 and cz0 < z1:
                    occ |= (xc - cx) ** 2 + (yc - cy) ** 2 <= (r + half_diag * 0.5) ** 2
        self._occ_cache[key] = (occ, origin)
        return occ.copy(), origin

    def _all_cylinders(self) -> npt.NDArray[np.float64]:
        """Opaque and glass cylinders together (both are solids); no copy when there is no glass one."""
        if not len(self.glass_cylinders):
            return self.cylinders
        return np.concatenate([self.cylinders.reshape(-1, 5), self.glass_cylinders])

    def outer_bounds_xy_m(self) -> tuple[float, float, float, float]:
        """The x-y extent of all geometry (walls included)."""
        parts = [self.boxes[:, [0, 1, 3, 4]]]
        if len(self.glass):
            parts.append(self.glass[:, [0, 1, 3, 4]])
        allb = np.concatenate(parts, axis=0)
        return (
            float(allb[:, 0].min()),
            float(allb[:, 1].min()),
            float(allb[:, 2].max()),
            float(allb[:, 3].max()),
        )

    def collides(self, x_m: float, y_m: float, radius_m: float) -> bool:
        """True when a disc of ``radius_m`` at (x, y) touches any solid below 2 m (glass counts as solid)."""
        if radius_m < 0:
            raise InputError(f"radius_m must be >= 0, got {radius_m}")
        bxmin, bymin, bxmax, bymax = self.bounds_xy_m
        if not (bxmin + radius_m <= x_m <= bxmax - radius_m and bymin + radius_m <= y_m <= bymax - radius_m):
            return True
        for solids in (self.boxes, self.glass):
            if not len(solids):
                continue
            low = solids[:, 2] < 2.0
            dx = np.maximum(np.maximum(solids[:, 0] - x_m, x_m - solids[:, 3]), 0.0)
            dy = np.maximum(np.maximum(solids[:, 1] - y_m, y_m - solids[:, 4]), 0.0)
            if np.any(low & (dx * dx + dy * dy < radius_m * radius_m)):
                return True
        c = self._all_cylinders()
        if len(c):
            d2 = (c[:, 0] - x_m) ** 2 + (c[:, 1] - y_m) ** 2
            if np.any((c[:, 3] < 2.0) & (d2 < (c[:, 2] + radius_m) ** 2)):
                return True
        return False

    def free_space_sampler(self, rng: np.random.Generator, clearance_m: float = 0.35) -> tuple[float, float]:
        """A uniformly drawn (x, y) whose disc of ``clearance_m`` is collision-free."""
        xmin, ymin, xmax, ymax = self.bounds_xy_m
        for _ in range(10000):
            x = float(rng.uniform(xmin + clearance_m, xmax - clearance_m))
            y = float(rng.uniform(ymin + clearance_m, ymax - clearance_m))
            if not self.collides(x, y, clearance_m):
                return x, y
        raise InputError(f"scene {self.category!r} has no free space for clearance {clearance_m} m")
