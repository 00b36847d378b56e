"""Pose-aligned multi-view reference depth D* (Section III.C) from recorded depth and poses only.

For the current frame t, every frame j of a buffer around it is back-projected with its pose,
transformed into frame t and z-buffered onto t's pixel grid, giving one candidate depth per frame and
pixel. At each pixel the candidates (t's own measurement first) vote: candidate i is supported by every
candidate within its tolerance, and the best-supported one wins if at least ``min_support`` candidates
agree. Real static geometry reprojects onto itself from every view; view-dependent artifacts (glare
spikes, phantom depths that move with the camera) land elsewhere, so they find no support and are
outvoted by what the other views saw at that pixel.

Points below the floor plane (mirror images in a glossy floor, which are multi-view consistent) are
removed before voting; ``below_floor`` reports them so the target can label them unreliable.

D*(u) is t's own measurement where that measurement is among the winners (consistent geometry keeps
its exact depth, so clean pixels get the target R* = 1), else the mean of the winning candidates (the
geometry the other views agree on), else 0 (no reference: the pixel is left unlabelled).

The tolerance is ``k_sigma * sigma(d) + rel_tol * d + local step``: the sensor noise model, a
pose/calibration allowance, and the depth change to the next pixel in the candidate's own map,
because a reprojected point is splatted onto the 2x2 pixels around it (up to one pixel from its own
position) and on a floor seen at a grazing angle depth changes by decimetres per pixel at 320x240. The step term is capped at
``step_cap * d`` so that depth discontinuities do not widen it without bound.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
from pydantic import BaseModel, ConfigDict, Field

from glareguard.camera import Intrinsics, backproject, camera_to_world, check_pose
from glareguard.errors import InputError
from glareguard.reference.sigma import SigmaModel
from glareguard.reference.targets import check_depth

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]


class MultiViewSettings(BaseModel):
    """Buffer and consistency tolerances of the multi-view reference."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    past_frames: int = Field(default=4, ge=0, description="earlier frames in the buffer")
    future_frames: int = Field(default=4, ge=0, description="later frames (offline precompute only)")
    stride: int = Field(default=4, ge=1, description="frames between buffer entries (parallax)")
    min_support: int = Field(default=3, ge=2, description="agreeing candidates (incl. itself) to accept")
    k_sigma: float = Field(default=3.0, gt=0)
    rel_tol: float = Field(default=0.01, ge=0, description="pose/calibration allowance, fraction of d")
    step_cap: float = Field(default=0.05, ge=0, description="cap of the pixel-step term, fraction of d")
    floor_z_m: float | None = Field(
        default=0.0,
        description="world floor height (docs/design.md section 2: z = 0); None disables the floor check",
    )
    floor_margin_m: float = Field(
        default=0.05, ge=0, description="points this far below the floor are impossible"
    )
    range_min_m: float = Field(default=0.17, ge=0)
    range_max_m: float = Field(default=10.0, gt=0)
    sigma: SigmaModel = SigmaModel()


def reproject(depth_src_m: F32, T_world_src: F64, T_world_dst: F64, intrinsics: Intrinsics) -> F32:
    """Depth of frame ``src`` as seen from the ``dst`` pose, z-buffered (nearest wins), 0 = no point.

    Each point covers the 2x2 pixels around its projection (see the comment below).

    Both frames share ``intrinsics`` (whose width/height must match the depth array).
    """
    h, w = depth_src_m.shape
    if (h, w) != intrinsics.shape:
        raise InputError(f"depth shape {(h, w)} does not match intrinsics {intrinsics.shape}")
    pts = camera_to_world(backproject(depth_src_m, intrinsics), np.linalg.inv(T_world_dst) @ T_world_src)
    zd = pts[2]
    front = zd > 1e-6
    zd = zd[front]
    # Splat every point onto the 2x2 pixels around its sub-pixel position: a view closer to the
    # surface than the source magnifies it, and single-pixel splats would leave it full of gaps.
    uf = pts[0, front] / zd * intrinsics.fx + intrinsics.cx
    vf = pts[1, front] / zd * intrinsics.fy + intrinsics.cy
    u0 = np.floor(uf).astype(np.int64)
    v0 = np.floor(vf).astype(np.int64)
    out = np.full(h * w, np.inf, dtype=np.float64)
    for du in (0, 1):
        for dv in (0, 1):
            ud, vd = u0 + du, v0 + dv
            inside = (ud >= 0) & (ud < w) & (vd >= 0) & (vd < h)
            np.minimum.at(out, vd[inside] * w + ud[inside], zd[inside])
    out[~np.isfinite(out)] = 0.0
    return out.reshape(h, w).astype(np.float32)


def local_step(depth_m: F32) -> F32:
    """Largest |depth difference| to a valid 4-neighbour, per pixel (0 where no valid neighbour)."""
    d = depth_m
    valid = d > 0
    out = np.zeros_like(d)
    dv = np.where(valid[:-1] & valid[1:], np.abs(d[1:] - d[:-1]), 0.0)
    out[:-1] = np.maximum(out[:-1], dv)
    out[1:] = np.maximum(out[1:], dv)
    du = np.where(valid[:, :-1] & valid[:, 1:], np.abs(d[:, 1:] - d[:, :-1]), 0.0)
    out[:, :-1] = np.maximum(out[:, :-1], du)
    out[:, 1:] = np.maximum(out[:, 1:], du)
    return out


def tolerance(depth_m: F32, step_m: F32, settings: MultiViewSettings) -> F32:
    """Consistency tolerance per pixel for candidates of depth ``depth_m`` (see module docstring)."""
    step = np.minimum(step_m, settings.step_cap * depth_m)
    tol: F32 = (settings.k_sigma * settings.sigma(depth_m) + settings.rel_tol * depth_m + step).astype(
        np.float32
    )
    return tol


def consensus(current_m: F32, candidates_m: Sequence[F32], settings: MultiViewSettings) -> F32:
    """Reference depth from the current measurement and reprojected candidates (module docstring)."""
    stack = np.stack([current_m, *candidates_m]).astype(np.float32)  # (K+1, H, W)
    valid = stack > 0
    tol = np.stack([tolerance(c, local_step(c), settings) for c in stack])
    # agree[i, k] = candidate k lies within candidate i's tolerance (both valid)
    diff = np.abs(stack[:, None] - stack[None, :])
    agree = (diff <= tol[:, None]) & valid[:, None] & valid[None, :]
    support = agree.sum(axis=1)  # (K+1, H, W)
    best = np.argmax(support, axis=0)  # ties go to the lowest index: the current measurement first
    best_support = np.take_along_axis(support, best[None], axis=0)[0]
    winners = np.take_along_axis(agree, best[None, None], axis=0)[0]  # (K+1, H, W)
    mean = np.where(winners, stack, 0.0).sum(axis=0) / np.maximum(winners.sum(axis=0), 1)
    ok = best_support >= settings.min_support
    ref = np.where(winners[0], current_m, mean)
    return np.where(ok, ref, 0.0).astype(np.float32)


def below_floor(
    depth_m: F32, T_world_camera: F64, intrinsics: Intrinsics, settings: MultiViewSettings
) -> npt.NDArray[np.bool_]:
    """Pixels whose measured point lies more than ``floor_margin_m`` below the floor plane.

    Such points cannot be real geometry for a robot on the floor: they are mirror images in a glossy
    floor (the reflection of the ceiling or of obstacles), which are multi-view *consistent* (a planar
    mirror creates a rigid virtual scene), so the reprojection check alone would keep them.
    """
    h, w = depth_m.shape
    if settings.floor_z_m is None:
        return np.zeros((h, w), dtype=bool)
    v, u = np.mgrid[0:h, 0:w]
    ray_z = (
        T_world_camera[2, 0] * (u - intrinsics.cx) / intrinsics.fx
        + T_world_camera[2, 1] * (v - intrinsics.cy) / intrinsics.fy
        + T_world_camera[2, 2]
    )
    z_world = T_world_camera[2, 3] + depth_m * ray_z
    out: npt.NDArray[np.bool_] = (depth_m > 0) & (z_world < settings.floor_z_m - settings.floor_margin_m)
    return out


def _gate(depth_m: F32, T_world_camera: F64, intrinsics: Intrinsics, settings: MultiViewSettings) -> F32:
    inside = (depth_m >= settings.range_min_m) & (depth_m <= settings.range_max_m)
    inside &= ~below_floor(depth_m, T_world_camera, intrinsics, settings)
    return np.where(inside, depth_m, 0.0).astype(np.float32)


def buffer_indices(index: int, length: int, settings: MultiViewSettings) -> list[int]:
    """Frame indices of the strided buffer around ``index`` (the current frame excluded)."""
    ks = [*range(-settings.past_frames, 0), *range(1, settings.future_frames + 1)]
    return [index + k * settings.stride for k in ks if 0 <= index + k * settings.stride < length]


def multiview_reference(
    depths_m: Sequence[F32],
    poses: Sequence[F64],
    index: int,
    intrinsics: Intrinsics,
    settings: MultiViewSettings | None = None,
) -> F32:
    """D* for frame ``index`` of a sequence of depth maps (H, W) float32 metres and their poses.

    Uses the frames ``index + k * stride`` for ``k`` in ``-past_frames .. future_frames`` that exist:
    consecutive frames at 30 FPS are a few centimetres apart, too little parallax to tell an artifact
    that moves with the camera from geometry, so the buffer is strided. Depth outside the range gate,
    and points below the floor (``below_floor``), count as no measurement.
    """
    s = settings or MultiViewSettings()
    if len(depths_m) != len(poses):
        raise InputError(f"{len(depths_m)} depth maps but {len(poses)} poses")
    if not 0 <= index < len(depths_m):
        raise InputError(f"frame index {index} outside 0..{len(depths_m) - 1}")
    buffer = buffer_indices(index, len(depths_m), s)
    for j in (index, *buffer):
        check_depth(depths_m[j], f"depth[{j}]")
        check_pose(poses[j], f"pose[{j}]")
    current = _gate(depths_m[index], poses[index], intrinsics, s)
    cands = [
        reproject(_gate(depths_m[j], poses[j], intrinsics, s), poses[j], poses[index], intrinsics)
        for j in buffer
    ]
    return consensus(current, cands, s)
