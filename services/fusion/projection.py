"""Camera model of the fusion core: input checks, validity/range gate, back-projection, world transform.

Conventions (docs/design.md section 2): depth is float32 metres (H, W) with 0.0 = no measurement; the
camera optical frame is x right, y down, z forward; ``T_world_camera`` maps camera points to the world (z up).
The arithmetic here is written term by term in the same order as the numba kernel in ``kernels.py``
(no BLAS matmul), so the numpy reference and the kernel produce bit-identical cells.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
import numpy.typing as npt

from glareguard.camera import Intrinsics, check_pose
from glareguard.errors import InputError
from glareguard.services.fusion.settings import BandSettings, RangeSettings, SensorSettings

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]


@numba.njit(cache=True, nogil=True)
def _first_bad_depth(depth: F32) -> tuple[int, int]:
    """(kind, flat index) of the first bad value: kind 0 none, 1 NaN/inf, 2 negative."""
    flat = depth.ravel()
    for i in range(flat.size):
        v = flat[i]
        if not np.isfinite(v):
            return 1, i
        if v < 0.0:
            return 2, i
    return 0, -1


@numba.njit(cache=True, nogil=True)
def _first_bad_unit(values: F32) -> tuple[int, int]:
    """(kind, flat index) of the first value that is NaN/inf (kind 1) or outside [0, 1] (kind 2)."""
    flat = values.ravel()
    for i in range(flat.size):
        v = flat[i]
        if not np.isfinite(v):
            return 1, i
        if v < 0.0 or v > 1.0:
            return 2, i
    return 0, -1


@numba.njit(cache=True, nogil=True)
def _any_bad_pair(depth: F32, rel: F32) -> bool:
    """True if a depth is NaN/inf/negative or a reliability NaN/inf/outside [0, 1] (branch-free scan)."""
    d = depth.ravel()
    r = rel.ravel()
    bad = 0
    for i in range(d.size):
        dv = d[i]
        rv = r[i]
        ok = (dv >= 0.0) & (dv < np.inf) & (rv >= 0.0) & (rv <= 1.0)
        bad |= not ok
    return bad != 0


@numba.njit(cache=True, nogil=True)
def _any_bad_depth(depth: F32) -> bool:
    """True if any depth is NaN, inf or negative (branch-free scan; details come from _first_bad_depth)."""
    d = depth.ravel()
    bad = 0
    for i in range(d.size):
        dv = d[i]
        bad |= not ((dv >= 0.0) & (dv < np.inf))
    return bad != 0


def _as_float32_image(arr: object, name: str, shape: tuple[int, int]) -> F32:
    if not isinstance(arr, np.ndarray):
        raise InputError(f"{name} must be a numpy array, got {type(arr).__name__}")
    if arr.shape != shape:
        raise InputError(f"{name} has shape {arr.shape}, but the intrinsics say (H, W) = {shape}")
    if not np.issubdtype(arr.dtype, np.floating):
        raise InputError(f"{name} must be a float array (float32), got dtype {arr.dtype}")
    return np.ascontiguousarray(arr, dtype=np.float32)


def check_depth(depth: object, intrinsics: Intrinsics) -> F32:
    """Return ``depth`` as contiguous float32 (H, W) or raise ``InputError`` saying what is wrong."""
    out = _as_float32_image(depth, "depth_m", intrinsics.shape)
    if not _any_bad_depth(out):
        return out
    kind, idx = _first_bad_depth(out)
    if kind:
        row, col = divmod(idx, intrinsics.width)
        what = "NaN or inf" if kind == 1 else f"negative ({float(out.flat[idx])})"
        raise InputError(f"depth_m is {what} at pixel (row {row}, col {col}); use 0.0 for no measurement")
    return out


def check_reliability(reliability: object, intrinsics: Intrinsics) -> F32:
    """Return ``reliability`` as contiguous float32 (H, W) in [0, 1] or raise ``InputError``."""
    out = _as_float32_image(reliability, "reliability", intrinsics.shape)
    kind, idx = _first_bad_unit(out)
    if kind:
        row, col = divmod(idx, intrinsics.width)
        what = "NaN or inf" if kind == 1 else f"{float(out.flat[idx])}, outside [0, 1]"
        raise InputError(f"reliability is {what} at pixel (row {row}, col {col})")
    return out


def check_depth_and_reliability(
    depth: object, reliability: object, intrinsics: Intrinsics
) -> tuple[F32, F32]:
    """``check_depth`` and ``check_reliability`` in one pass over the pixels (same errors, same messages)."""
    d = _as_float32_image(depth, "depth_m", intrinsics.shape)
    r = _as_float32_image(reliability, "reliability", intrinsics.shape)
    if _any_bad_pair(d, r):
        # Let the single-image checks produce the message (depth problems are reported first).
        check_depth(d, intrinsics)
        check_reliability(r, intrinsics)
    return d, r


def check_camera_pose(pose: object) -> F64:
    """Return ``T_world_camera`` as float64 (4, 4) or raise ``InputError`` (finite, rigid)."""
    if not isinstance(pose, np.ndarray):
        raise InputError(f"T_world_camera must be a numpy array, got {type(pose).__name__}")
    if not np.issubdtype(pose.dtype, np.floating):
        raise InputError(f"T_world_camera must be a float array, got dtype {pose.dtype}")
    check_pose(pose, "T_world_camera")
    # A copy, never a view: a pose decoded from the wire is read-only, and numba compiles (and caches)
    # a separate kernel for read-only arrays, which would stall the first live frame.
    return np.array(pose, dtype=np.float64, order="C", copy=True)


def valid_mask(depth_m: F32, sensor: SensorSettings) -> npt.NDArray[np.bool_]:
    """Pixels with a measurement inside the sensor range [range_min_m, range_max_m] (bool (H, W))."""
    return (depth_m > 0.0) & (depth_m >= sensor.range_min_m) & (depth_m <= sensor.range_max_m)


@dataclass(frozen=True)
class ProjectedPixels:
    """Valid pixels projected into the world.

    ``flat_index`` int64 (N,) row-major pixel index, ``camera`` float64 (N, 3) camera-frame points,
    ``world`` float64 (N, 3), ``range_m`` float64 (N,) Euclidean distance from the optical centre.
    """

    flat_index: I64
    camera: F64
    world: F64
    range_m: F64


def backproject(
    depth_m: F32, intrinsics: Intrinsics, pose: F64, mask: npt.NDArray[np.bool_]
) -> ProjectedPixels:
    """x_c = D K^-1 [u v 1]^T and x_w = T x_c for the pixels in ``mask`` (row-major order)."""
    flat_index = np.flatnonzero(mask).astype(np.int64)
    v, u = np.divmod(flat_index, intrinsics.width)
    d = depth_m.ravel()[flat_index].astype(np.float64)
    x = (u.astype(np.float64) - intrinsics.cx) / intrinsics.fx * d
    y = (v.astype(np.float64) - intrinsics.cy) / intrinsics.fy * d
    z = d
    t = pose
    wx = t[0, 0] * x + t[0, 1] * y + t[0, 2] * z + t[0, 3]
    wy = t[1, 0] * x + t[1, 1] * y + t[1, 2] * z + t[1, 3]
    wz = t[2, 0] * x + t[2, 1] * y + t[2, 2] * z + t[2, 3]
    rng = np.sqrt(x * x + y * y + z * z)
    return ProjectedPixels(
        flat_index=flat_index,
        camera=np.stack([x, y, z], axis=1),
        world=np.stack([wx, wy, wz], axis=1),
        range_m=rng,
    )


@dataclass(frozen=True)
class EndpointClasses:
    """Per projected pixel: obstacle endpoint (in band, within mark range) or floor hit (free evidence)."""

    obstacle: npt.NDArray[np.bool_]
    floor: npt.NDArray[np.bool_]
    below_top: npt.NDArray[np.bool_]


def classify_endpoints(proj: ProjectedPixels, band: BandSettings, ranges: RangeSettings) -> EndpointClasses:
    """Split endpoints by world height: band -> obstacle (<= mark range), below band -> floor (<= clear range).

    ``below_top`` marks endpoints at or below the band top; only those cast free-space rays (an endpoint
    above the band says nothing about the band below the ray, e.g. under a table top).
    """
    wz = proj.world[:, 2]
    below_top = wz <= band.z_max_m
    in_band = below_top & (wz >= band.z_min_m)
    obstacle = in_band & (proj.range_m <= ranges.mark_range_m)
    floor = (wz < band.z_min_m) & (proj.range_m <= ranges.clear_range_m)
    return EndpointClasses(obstacle=obstacle, floor=floor, below_top=below_top)
