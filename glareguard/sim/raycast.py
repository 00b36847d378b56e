"""Analytic ray casting of a ``Scene`` from a pinhole camera (numba, one core).

Primitives: axis-aligned boxes (slab test), vertical cylinders with caps, thin glass slabs, glass
vertical cylinders (bottles and jars: hollow, so the IR pattern passes through), the floor (z = 0) and
the ceiling plane. Each primitive's projected bounding box is binned into 16 x 16 pixel
tiles once per frame, so a pixel tests only the few primitives that can cover it.

Rays are parametrised by camera depth: the direction is ``R @ [(u - cx) / fx, (v - cy) / fy, 1]``, so the
hit parameter *is* the z-depth of the optical frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from numba import njit

from glareguard.sim import materials as M
from glareguard.sim.shading import hash01

TILE = 16
_EPS = 1e-6
_INF = 1e30
PANE_CELL_M = 0.6  # lattice of the pane field: mirroring patches are ~1-2 m across on a pane


@dataclass
class RayHits:
    """Per-pixel results of one cast (all (H, W) unless noted).

    ``depth_gt`` float32: z-depth of the first surface, glass included (0 = nothing within range);
    ``depth_opaque`` float32: z-depth of the first opaque surface (what IR sees through glass);
    ``depth_mirror`` float32: z-depth of the mirror image seen in the first surface if it is glossy
    (glossy floors: the reflected path to the room's bounds; glass: the reflected path to the first
    object, floor, ceiling or wall it meets, so a pane's mirror images are the room's objects at fixed
    world positions behind it; else 0); ``pane_field`` float32: for glass pixels a smooth value-noise
    field in [0, 1] anchored to the world point where the ray meets the pane (lattice
    ``PANE_CELL_M``), which fixes *where* a pane mirrors, independent of the viewpoint (0 elsewhere);
    ``material`` int16 of the first surface and ``opaque_material``;
    ``point`` float32 (H, W, 3) world point of the opaque hit; ``normal`` float32 (H, W, 3) its normal;
    ``glass_normal`` float32 (H, W, 3) normal of the glass pane (zero where none); ``ray`` float32
    (H, W, 3) unit world direction of the pixel ray.
    """

    depth_gt: npt.NDArray[np.float32]
    depth_opaque: npt.NDArray[np.float32]
    depth_mirror: npt.NDArray[np.float32]
    pane_field: npt.NDArray[np.float32]
    material: npt.NDArray[np.int16]
    opaque_material: npt.NDArray[np.int16]
    point: npt.NDArray[np.float32]
    normal: npt.NDArray[np.float32]
    glass_normal: npt.NDArray[np.float32]
    ray: npt.NDArray[np.float32]

    @staticmethod
    def empty(height: int, width: int) -> RayHits:
        return RayHits(
            depth_gt=np.zeros((height, width), np.float32),
            depth_opaque=np.zeros((height, width), np.float32),
            depth_mirror=np.zeros((height, width), np.float32),
            pane_field=np.zeros((height, width), np.float32),
            material=np.zeros((height, width), np.int16),
            opaque_material=np.zeros((height, width), np.int16),
            point=np.zeros((height, width, 3), np.float32),
            normal=np.zeros((height, width, 3), np.float32),
            glass_normal=np.zeros((height, width, 3), np.float32),
            ray=np.zeros((height, width, 3), np.float32),
        )


@njit(cache=True, error_model="numpy")
def _prim_bounds(prims: np.ndarray, kind: int, k: int) -> tuple[float, float, float, float, float, float]:
    if kind == 1:  # cylinder -> its bounding box
        cx, cy, r = prims[k, 0], prims[k, 1], prims[k, 2]
        return cx - r, cy - r, prims[k, 3], cx + r, cy + r, prims[k, 4]
    return prims[k, 0], prims[k, 1], prims[k, 2], prims[k, 3], prims[k, 4], prims[k, 5]


@njit(cache=True, error_model="numpy")
def _bin_tiles(
    o: np.ndarray,
    rot: np.ndarray,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    width: int,
    height: int,
    boxes: np.ndarray,
    cyls: np.ndarray,
    glass: np.ndarray,
    glass_cyls: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Per tile, the indices of primitives whose projected bounds touch it (CSR: start, indices)."""
    tw = (width + TILE - 1) // TILE
    th = (height + TILE - 1) // TILE
    nb, nc, ng = boxes.shape[0], cyls.shape[0], glass.shape[0]
    n = nb + nc + ng + glass_cyls.shape[0]
    rect = np.empty((n, 4), np.int64)  # tile x0, y0, x1, y1 inclusive; x0 > x1 = not visible
    for p in range(n):
        if p < nb:
            b = _prim_bounds(boxes, 0, p)
        elif p < nb + nc:
            b = _prim_bounds(cyls, 1, p - nb)
        elif p < nb + nc + ng:
            b = _prim_bounds(glass, 0, p - nb - nc)
        else:
            b = _prim_bounds(glass_cyls, 1, p - nb - nc - ng)
        umin, vmin, umax, vmax = _INF, _INF, -_INF, -_INF
        n_front, n_behind = 0, 0
        for c in range(8):
            wx = b[3] if (c & 1) else b[0]
            wy = b[4] if (c & 2) else b[1]
            wz = b[5] if (c & 4) else b[2]
            dx, dy, dz = wx - o[0], wy - o[1], wz - o[2]
            xc = rot[0, 0] * dx + rot[1, 0] * dy + rot[2, 0] * dz
            yc = rot[0, 1] * dx + rot[1, 1] * dy + rot[2, 1] * dz
            zc = rot[0, 2] * dx + rot[1, 2] * dy + rot[2, 2] * dz
            if zc > 1e-3:
                n_front += 1
                u = fx * xc / zc + cx
                v = fy * yc / zc + cy
                umin, umax = min(umin, u), max(umax, u)
                vmin, vmax = min(vmin, v), max(vmax, v)
            else:
                n_behind += 1
        if n_front == 0:
            rect[p, 0], rect[p, 1], rect[p, 2], rect[p, 3] = 1, 1, 0, 0
        elif n_behind > 0:
            rect[p, 0], rect[p, 1], rect[p, 2], rect[p, 3] = 0, 0, tw - 1, th - 1
        else:
            x0 = int(max(np.floor(umin - 1) // TILE, 0))
            y0 = int(max(np.floor(vmin - 1) // TILE, 0))
            x1 = int(min(np.floor(umax + 1) // TILE, tw - 1))
            y1 = int(min(np.floor(vmax + 1) // TILE, th - 1))
            rect[p, 0], rect[p, 1], rect[p, 2], rect[p, 3] = x0, y0, x1, y1
    counts = np.zeros(tw * th + 1, np.int64)
    for p in range(n):
        for ty in range(rect[p, 1], rect[p, 3] + 1):
            for tx in range(rect[p, 0], rect[p, 2] + 1):
                counts[ty * tw + tx + 1] += 1
    start = np.cumsum(counts)
    fill = start[:-1].copy()
    idx = np.empty(start[-1], np.int64)
    for p in range(n):
        for ty in range(rect[p, 1], rect[p, 3] + 1):
            for tx in range(rect[p, 0], rect[p, 2] + 1):
                t = ty * tw + tx
                idx[fill[t]] = p
                fill[t] += 1
    return start, idx


@njit(cache=True, error_model="numpy", inline="always")
def _hit_box(
    ox: float, oy: float, oz: float, dx: float, dy: float, dz: float, b: np.ndarray, k: int
) -> tuple[float, int]:
    """Entry parameter of the ray into box k and the entry axis*2 + (1 if the max face) (or INF, -1)."""
    t0, t1, ax = -_INF, _INF, -1
    for a in range(3):
        oa = ox if a == 0 else (oy if a == 1 else oz)
        da = dx if a == 0 else (dy if a == 1 else dz)
        lo, hi = b[k, a], b[k, a + 3]
        if abs(da) < 1e-12:
            if oa < lo or oa > hi:
                return _INF, -1
            continue
        ta, tb = (lo - oa) / da, (hi - oa) / da
        face = a * 2
        if ta > tb:
            ta, tb = tb, ta
            face = a * 2 + 1
        if ta > t0:
            t0, ax = ta, face
        t1 = min(t1, tb)
        if t0 > t1:
            return _INF, -1
    if t0 <= _EPS:
        return _INF, -1
    return t0, ax


@njit(cache=True, error_model="numpy", inline="always")
def _hit_cyl(
    ox: float, oy: float, oz: float, dx: float, dy: float, dz: float, c: np.ndarray, k: int
) -> tuple[float, int]:
    """Entry parameter into vertical cylinder k; face 0 = side, 1 = top cap."""
    cx, cy, r, z0, z1 = c[k, 0], c[k, 1], c[k, 2], c[k, 3], c[k, 4]
    best, face = _INF, -1
    a = dx * dx + dy * dy
    if a > 1e-12:
        px, py = ox - cx, oy - cy
        bq = px * dx + py * dy
        cq = px * px + py * py - r * r
        disc = bq * bq - a * cq
        if disc >= 0.0:
            t = (-bq - np.sqrt(disc)) / a
            if t > _EPS:
                z = oz + t * dz
                if z0 <= z <= z1:
                    best, face = t, 0
    if dz < 0.0 and oz > z1:
        t = (z1 - oz) / dz
        if _EPS < t < best:
            hx, hy = ox + t * dx - cx, oy + t * dy - cy
            if hx * hx + hy * hy <= r * r:
                best, face = t, 1
    return best, face


@njit(cache=True, error_model="numpy", inline="always")
def _box_normal(face: int) -> tuple[float, float, float]:
    """Outward unit normal of the box face ``axis * 2 + (1 if the max face)`` (``_hit_box``'s code)."""
    s = 1.0 if (face & 1) else -1.0
    if face // 2 == 0:
        return s, 0.0, 0.0
    if face // 2 == 1:
        return 0.0, s, 0.0
    return 0.0, 0.0, s


@njit(cache=True, error_model="numpy", inline="always")
def _cyl_normal(
    ox: float, oy: float, dx: float, dy: float, t: float, face: int, c: np.ndarray, k: int
) -> tuple[float, float, float]:
    """Outward unit normal where the ray meets cylinder k at ``t`` on ``face`` (0 side, 1 top cap)."""
    if face == 1:
        return 0.0, 0.0, 1.0
    hx = ox + t * dx - c[k, 0]
    hy = oy + t * dy - c[k, 1]
    hn = np.sqrt(hx * hx + hy * hy)
    return hx / hn, hy / hn, 0.0


@njit(cache=True, error_model="numpy", inline="always")
def _exit_room(px: float, py: float, pz: float, rx: float, ry: float, rz: float, room: np.ndarray) -> float:
    """Distance from an interior point along a unit direction to the room's bounding box."""
    t = _INF
    for a in range(3):
        p = px if a == 0 else (py if a == 1 else pz)
        r = rx if a == 0 else (ry if a == 1 else rz)
        if r > 1e-9:
            t = min(t, (room[a + 3] - p) / r)
        elif r < -1e-9:
            t = min(t, (room[a] - p) / r)
    return max(t, 0.0)


@njit(cache=True, error_model="numpy", inline="always")
def _trace_reflected(
    px: float,
    py: float,
    pz: float,
    rx: float,
    ry: float,
    rz: float,
    boxes: np.ndarray,
    cyls: np.ndarray,
    ceil_z: float,
    room: np.ndarray,
) -> float:
    """Distance along a unit direction from a point on a pane to the first opaque surface it meets.

    Every box and cylinder is tested (a reflected ray leaves the tiles of the camera's view), then the
    floor and the ceiling; the room's bounds cap it. Other panes are not reflected again.
    """
    best = _exit_room(px, py, pz, rx, ry, rz, room)
    if rz < -1e-12:
        best = min(best, -pz / rz)
    elif rz > 1e-12:
        best = min(best, (ceil_z - pz) / rz)
    for k in range(boxes.shape[0]):
        t, _f = _hit_box(px, py, pz, rx, ry, rz, boxes, k)
        best = min(best, t)
    for k in range(cyls.shape[0]):
        t, _f = _hit_cyl(px, py, pz, rx, ry, rz, cyls, k)
        best = min(best, t)
    return best


@njit(cache=True, error_model="numpy", inline="always")
def _pane_field(px: float, py: float, pz: float, seed: int) -> float:
    """Trilinear value noise of the world point (lattice ``PANE_CELL_M``), in [0, 1]."""
    fx, fy, fz = px / PANE_CELL_M, py / PANE_CELL_M, pz / PANE_CELL_M
    ix, iy, iz = int(np.floor(fx)), int(np.floor(fy)), int(np.floor(fz))
    ax, ay, az = fx - ix, fy - iy, fz - iz
    # smoothstep weights: no visible lattice creases in the patches' outlines
    ax, ay, az = ax * ax * (3 - 2 * ax), ay * ay * (3 - 2 * ay), az * az * (3 - 2 * az)
    acc = 0.0
    for dx in range(2):
        wx = ax if dx else 1.0 - ax
        for dy in range(2):
            wy = ay if dy else 1.0 - ay
            for dz in range(2):
                wz = az if dz else 1.0 - az
                acc += wx * wy * wz * hash01(ix + dx + 7919 * (iz + dz), iy + dy, seed * 131 + 17)
    return acc


@njit(cache=True, error_model="numpy")
def cast(
    o: np.ndarray,
    rot: np.ndarray,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    width: int,
    height: int,
    boxes: np.ndarray,
    box_mat: np.ndarray,
    cyls: np.ndarray,
    cyl_mat: np.ndarray,
    glass: np.ndarray,
    glass_cyls: np.ndarray,
    floor_mat: int,
    ceil_z: float,
    room: np.ndarray,
    glossy: np.ndarray,
    max_depth: float,
    depth_gt: np.ndarray,
    depth_opaque: np.ndarray,
    depth_mirror: np.ndarray,
    pane_field: np.ndarray,
    material: np.ndarray,
    opaque_material: np.ndarray,
    point: np.ndarray,
    normal: np.ndarray,
    glass_normal: np.ndarray,
    ray: np.ndarray,
    field_seed: int,
) -> None:
    """Fill the output buffers (see ``RayHits``) for camera position ``o`` and rotation ``rot``."""
    start, idx = _bin_tiles(o, rot, fx, fy, cx, cy, width, height, boxes, cyls, glass, glass_cyls)
    tw = (width + TILE - 1) // TILE
    nb, nc, ng = boxes.shape[0], cyls.shape[0], glass.shape[0]
    ox, oy, oz = o[0], o[1], o[2]
    for v in range(height):
        yc = (v - cy) / fy
        for u in range(width):
            xc = (u - cx) / fx
            dx = rot[0, 0] * xc + rot[0, 1] * yc + rot[0, 2]
            dy = rot[1, 0] * xc + rot[1, 1] * yc + rot[1, 2]
            dz = rot[2, 0] * xc + rot[2, 1] * yc + rot[2, 2]
            dn = np.sqrt(dx * dx + dy * dy + dz * dz)
            ray[v, u, 0], ray[v, u, 1], ray[v, u, 2] = dx / dn, dy / dn, dz / dn
            best, bmat = _INF, -1
            nx, ny, nz = 0.0, 0.0, 0.0
            # Floor and ceiling planes.
            if dz < -1e-12:
                t = -oz / dz
                if t > _EPS:
                    best, bmat, nx, ny, nz = t, floor_mat, 0.0, 0.0, 1.0
            elif dz > 1e-12:
                t = (ceil_z - oz) / dz
                if t > _EPS:
                    best, bmat, nx, ny, nz = t, M.CEILING, 0.0, 0.0, -1.0
            gbest, gx, gy, gz = _INF, 0.0, 0.0, 0.0
            tile = (v // TILE) * tw + (u // TILE)
            for j in range(start[tile], start[tile + 1]):
                p = idx[j]
                if p < nb:
                    t, f = _hit_box(ox, oy, oz, dx, dy, dz, boxes, p)
                    if t < best:
                        best, bmat = t, box_mat[p]
                        nx, ny, nz = _box_normal(f)
                elif p < nb + nc:
                    k = p - nb
                    t, f = _hit_cyl(ox, oy, oz, dx, dy, dz, cyls, k)
                    if t < best:
                        best, bmat = t, cyl_mat[k]
                        nx, ny, nz = _cyl_normal(ox, oy, dx, dy, t, f, cyls, k)
                elif p < nb + nc + ng:
                    t, f = _hit_box(ox, oy, oz, dx, dy, dz, glass, p - nb - nc)
                    if t < gbest:
                        gbest = t
                        gx, gy, gz = _box_normal(f)
                else:
                    k = p - nb - nc - ng
                    t, f = _hit_cyl(ox, oy, oz, dx, dy, dz, glass_cyls, k)
                    if t < gbest:
                        gbest = t
                        gx, gy, gz = _cyl_normal(ox, oy, dx, dy, t, f, glass_cyls, k)
            if best >= _INF or best > max_depth:
                depth_gt[v, u] = 0.0
                depth_opaque[v, u] = 0.0
                depth_mirror[v, u] = 0.0
                pane_field[v, u] = 0.0
                material[v, u] = -1
                opaque_material[v, u] = -1
                continue
            depth_opaque[v, u] = best
            opaque_material[v, u] = bmat
            hx, hy, hz = ox + best * dx, oy + best * dy, oz + best * dz
            point[v, u, 0], point[v, u, 1], point[v, u, 2] = hx, hy, hz
            normal[v, u, 0], normal[v, u, 1], normal[v, u, 2] = nx, ny, nz
            rdx, rdy, rdz = dx / dn, dy / dn, dz / dn
            if gbest < best:
                depth_gt[v, u] = gbest
                material[v, u] = M.GLASS
                glass_normal[v, u, 0], glass_normal[v, u, 1], glass_normal[v, u, 2] = gx, gy, gz
                dot = rdx * gx + rdy * gy + rdz * gz
                px, py, pz = ox + gbest * dx, oy + gbest * dy, oz + gbest * dz
                s2 = _trace_reflected(
                    px, py, pz, rdx - 2 * dot * gx, rdy - 2 * dot * gy, rdz - 2 * dot * gz,
                    boxes, cyls, ceil_z, room,
                )  # fmt: skip
                depth_mirror[v, u] = gbest + s2 / dn
                pane_field[v, u] = _pane_field(px, py, pz, field_seed)
            else:
                depth_gt[v, u] = best
                material[v, u] = bmat
                glass_normal[v, u, 0], glass_normal[v, u, 1], glass_normal[v, u, 2] = 0.0, 0.0, 0.0
                pane_field[v, u] = 0.0
                if glossy[bmat] > 0.5:
                    dot = rdx * nx + rdy * ny + rdz * nz
                    s2 = _exit_room(
                        hx, hy, hz, rdx - 2 * dot * nx, rdy - 2 * dot * ny, rdz - 2 * dot * nz, room
                    )
                    depth_mirror[v, u] = best + s2 / dn
                else:
                    depth_mirror[v, u] = 0.0
