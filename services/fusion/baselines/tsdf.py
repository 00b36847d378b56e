"""Baseline TSDF fusion: nvblox-style projective TSDF on voxel columns, sliced to 2-D in the height band.

Voxels: each 2-D window cell carries a column of ``nz`` voxels covering the height band, so the voxel
footprint is the grid cell (0.05 m, as Table II's voxel size) and the voxel height is ``tsdf_voxel_m``;
voxel k of a column is centred at z_min + (k + 0.5) voxel. Only band voxels are stored (nothing else is
ever sliced). Integration per frame, as nvblox's projective integrator with constant weighting:
every voxel within the mark range in front of the camera is projected into the depth image (nearest
pixel); if that pixel holds a valid depth d and the voxel's camera depth is z, sdf = d - z; voxels with
sdf < -truncation (hidden behind the surface) are skipped; otherwise tsdf <- (tsdf w + min(sdf, trunc))
/ (w + 1), w <- min(w + 1, max_weight). Slice: a column is occupied evidence when any of its voxels has
weight > 0 and |tsdf| < voxel size (a surface in the band), free when it has observed voxels but none
near a surface, and unobserved otherwise. The 2-D layer takes p = 1 (surface) or 0 (free) for observed
columns and goes through the same hysteresis as RGF; the TSDF itself is the temporal filter.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import numpy.typing as npt

from glareguard.services.fusion.hysteresis import next_state

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]


def voxel_layers(z_min_m: float, z_max_m: float, voxel_m: float) -> int:
    """Number of voxels per column covering [z_min_m, z_max_m]."""
    return max(1, math.ceil((z_max_m - z_min_m) / voxel_m - 1e-9))


@numba.njit(cache=True, nogil=True)
def integrate_tsdf(
    depth: F32,
    pose: F64,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    range_min: float,
    range_max: float,
    max_dist: float,
    res: float,
    origin_ix: int,
    origin_iy: int,
    z0: float,
    voxel: float,
    trunc: float,
    max_weight: float,
    tsdf: F32,
    weight: F32,
) -> None:
    """Integrate one depth frame into ``tsdf``/``weight`` (float32 (rows, cols, nz)) in place."""
    h, w = depth.shape
    rows, cols, nz = tsdf.shape
    tx, ty, tz = pose[0, 3], pose[1, 3], pose[2, 3]
    # Rows of R^T: camera axis expressed in world coordinates.
    r00, r01, r02 = pose[0, 0], pose[1, 0], pose[2, 0]
    r10, r11, r12 = pose[0, 1], pose[1, 1], pose[2, 1]
    r20, r21, r22 = pose[0, 2], pose[1, 2], pose[2, 2]
    for r in range(rows):
        wy = (origin_iy + r + 0.5) * res
        for c in range(cols):
            wx = (origin_ix + c + 0.5) * res
            dx = wx - tx
            dy = wy - ty
            if dx * dx + dy * dy > max_dist * max_dist:
                continue
            for k in range(nz):
                wz = z0 + (k + 0.5) * voxel
                dz = wz - tz
                xc = r00 * dx + r01 * dy + r02 * dz
                yc = r10 * dx + r11 * dy + r12 * dz
                zc = r20 * dx + r21 * dy + r22 * dz
                if zc <= 1e-6 or zc > max_dist:
                    continue
                ui = math.floor(fx * xc / zc + cx + 0.5)
                vi = math.floor(fy * yc / zc + cy + 0.5)
                if ui < 0 or ui >= w or vi < 0 or vi >= h:
                    continue
                d = np.float64(depth[vi, ui])
                if not (d > 0.0 and d >= range_min and d <= range_max):
                    continue
                sdf = d - zc
                if sdf < -trunc:
                    continue
                if sdf > trunc:
                    sdf = trunc
                wo = np.float64(weight[r, c, k])
                tsdf[r, c, k] = np.float32((np.float64(tsdf[r, c, k]) * wo + sdf) / (wo + 1.0))
                weight[r, c, k] = np.float32(min(wo + 1.0, max_weight))


@numba.njit(cache=True, nogil=True)
def slice_tsdf(
    tsdf: F32,
    weight: F32,
    surface_m: float,
    t_on: float,
    t_off: float,
    p: F32,
    state: npt.NDArray[np.int8],
) -> None:
    """2-D evidence of every observed column -> ``p`` (1 surface / 0 free) and hysteresis ``state``."""
    rows, cols, nz = tsdf.shape
    for r in range(rows):
        for c in range(cols):
            observed = False
            surface = False
            for k in range(nz):
                if weight[r, c, k] > 0.0:
                    observed = True
                    if abs(tsdf[r, c, k]) < surface_m:
                        surface = True
                        break
            if not observed:
                continue
            pn = np.float32(1.0) if surface else np.float32(0.0)
            p[r, c] = pn
            state[r, c] = next_state(float(pn), state[r, c], t_on, t_off)
