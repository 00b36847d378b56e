"""Reliability-guided fusion (RGF), Eq. 3-4 of the paper, as a plain-numpy reference (``rgf_numpy``).

The rule, per frame and per grid cell g (docs/design.md section 3; the numba kernel in ``kernels.py``
runs the same rule and is tested to give bit-identical maps):

1. A pixel u is *valid* when its depth is in the sensor range; it is *accepted* when the gate passes:
   ``weighted_gate`` (paper default) R(u) >= tau_R with weight w = R(u); ``gate_only`` R(u) >= tau_R
   with w = 1; ``weighted_only`` every valid pixel, w = R(u). Pixels that fail the gate neither mark nor
   clear (Eq. 4).
2. Evidence entries of accepted pixels (world z, range = distance from the optical centre):
   endpoint in the height band [z_min, z_max] within the mark range -> obs = 1 in its cell, weight w;
   endpoint below the band (floor hit) within the clear range -> obs = 0 in its cell (with
   ``band.mirror_below_m`` set, an endpoint that far below the floor is first moved back along its ray
   to the floor, z = 0: a glossy floor's mirror image is a floor hit where the ray met the floor;
   with ``band.floor_clears`` false endpoints below the band are dropped here: no floor hit, no ray);
   endpoints at or below the band top cast a free-space ray on the ground plane from the camera cell
   towards the endpoint, stopping short of the endpoint cell (``raytrace.py``); beyond the clear range
   the ray is clipped at the clear range and clears its last cell too. Rays are traced once per
   *unique* target cell of the frame, not once per pixel (identical result: a ray only clears); a
   target outside the window still has its ray traced through the window. A clearing entry carries
   no weight: R * obs = 0 for any R, it only marks the cell as observed.
   Endpoints above the band give no evidence.
3. Like Nav2's ObstacleLayer, marking wins over clearing within a frame: a cell with an obstacle
   endpoint this frame ignores the rays through it and the floor hits in it (otherwise the foot of every
   wall, below the band, would dilute the wall's own cell). Its evidence is E = sum(w * obs) / (number
   of obstacle endpoints), the mean of R * obs over the entries it keeps. A cell with only floor hits
   and/or rays has E = 0 (every obs is 0).
4. Cells with evidence: p <- lambda p + (1 - lambda) E (Eq. 3, computed in float64, stored float32).
   Cells without keep p (Eq. 4). From p = 0.5 with R = 1, obs = 1: 0.85 * 0.5 + 0.15 = 0.575.
   This step is the update rule (``rules.py``): ``paper`` (Eq. 3, the default) or a named variant.
5. Hysteresis (``hysteresis.py``) on the cells that had evidence.

Consequence the paper leaves implicit (docs/design.md section 3): a cell seen only with reliability R converges to
p = R, so with R < T_on it is never marked, however often it is seen. Clearing (obs = 0) is not weighted
by R: p <- lambda p for any accepted pixel. Steps 1-3 and 5 are the paper's for every rule; a variant
changes only step 4, as another ``UpdateRule`` in ``rules.py`` (its name in ``UPDATE_RULES``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from glareguard.services.fusion.hysteresis import apply_hysteresis
from glareguard.services.fusion.kernels import KEY_BASE, KEY_OFFSET
from glareguard.services.fusion.raytrace import ray_cells
from glareguard.services.fusion.rules import PAPER, UpdateRule, run_rule
from glareguard.services.fusion.settings import FusionSettings, RgfMode

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]


@dataclass(frozen=True)
class FrameParams:
    """Everything one frame update needs besides the arrays (plain floats/ints for the numba kernel)."""

    fx: float
    fy: float
    cx: float
    cy: float
    range_min_m: float
    range_max_m: float
    z_min_m: float
    z_max_m: float
    floor_clip_z_m: float  # endpoints below this world z are moved to the floor (-inf: never)
    mark_range_m: float
    clear_range_m: float
    resolution_m: float
    origin_ix: int
    origin_iy: int
    gate: float
    use_weight: bool
    lambda_: float
    t_on: float
    t_off: float
    tau_r: float
    floor_clears: bool = True  # band.floor_clears: False drops endpoints below the band


def gate_for(mode: RgfMode, tau_r: float) -> tuple[float, bool]:
    """(gate threshold, use reliability as weight) of a Table VI variant; gate -1 accepts every pixel."""
    if mode == "weighted_gate":
        return tau_r, True
    if mode == "gate_only":
        return tau_r, False
    if mode == "weighted_only":
        return -1.0, True
    raise ValueError(f"unknown RGF mode {mode!r}")


def frame_params(
    settings: FusionSettings,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    origin: tuple[int, int],
    mode: RgfMode,
) -> FrameParams:
    """Collect the per-frame constants of ``settings`` for a window whose cell (0, 0) is ``origin``."""
    gate, use_weight = gate_for(mode, settings.rgf.tau_r)
    return FrameParams(
        fx=fx,
        fy=fy,
        cx=cx,
        cy=cy,
        range_min_m=settings.sensor.range_min_m,
        range_max_m=settings.sensor.range_max_m,
        z_min_m=settings.band.z_min_m,
        z_max_m=settings.band.z_max_m,
        floor_clip_z_m=-math.inf if settings.band.mirror_below_m is None else -settings.band.mirror_below_m,
        mark_range_m=settings.ranges.mark_range_m,
        clear_range_m=settings.ranges.clear_range_m,
        resolution_m=settings.grid.resolution_m,
        origin_ix=origin[0],
        origin_iy=origin[1],
        gate=gate,
        use_weight=use_weight,
        lambda_=settings.rgf.lambda_,
        t_on=settings.hysteresis.t_on,
        t_off=settings.hysteresis.t_off,
        tau_r=settings.rgf.tau_r,
        floor_clears=settings.band.floor_clears,
    )


def paper_evidence(
    sum_w: F64, n_marks: npt.NDArray[np.int64], cleared: npt.NDArray[np.bool_]
) -> tuple[F64, npt.NDArray[np.bool_]]:
    """(E, has evidence) per cell: E = sum(R obs) / marks where marked, 0 where only cleared (steps 3-4)."""
    has_mark = n_marks > 0
    observed = has_mark | cleared
    e = np.zeros(sum_w.shape, np.float64)
    e[has_mark] = sum_w[has_mark] / n_marks[has_mark]
    return e, observed


@dataclass(frozen=True)
class FrameCounts:
    """Pixel counts of one frame: valid (in range), valid with R < tau_R, all pixels with R < tau_R, and
    the pixels they were counted over (fewer than the frame's with ``rgf.pixel_stride`` > 1)."""

    n_valid: int
    n_low_valid: int
    n_low_all: int
    n_pixels: int


def valid_and_low(
    depth_m: npt.NDArray[np.floating],
    reliability: npt.NDArray[np.floating],
    range_min_m: float,
    range_max_m: float,
    tau_r: float,
) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
    """(valid: depth in the sensor range, low: R < tau_R) per pixel, compared in float64 as the kernel
    does (numpy would compare float32 against a weak Python float)."""
    d = np.asarray(depth_m, np.float64)
    valid = (d > 0.0) & (d >= range_min_m) & (d <= range_max_m)
    return valid, np.asarray(reliability, np.float64) < tau_r


def frame_counts(valid: npt.NDArray[np.bool_], low: npt.NDArray[np.bool_]) -> FrameCounts:
    """The ``FrameCounts`` of the masks of ``valid_and_low``."""
    return FrameCounts(int(valid.sum()), int((valid & low).sum()), int(low.sum()), int(valid.size))


def rgf_numpy(
    depth_m: F32,
    reliability: F32,
    pose: F64,
    params: FrameParams,
    p: F32,
    state: npt.NDArray[np.int8],
    accepted_out: F32,
    rule: UpdateRule = PAPER,
) -> FrameCounts:
    """One RGF frame update in plain numpy; updates ``p``, ``state`` and ``accepted_out`` in place.

    ``depth_m``/``reliability`` float32 (H, W) already checked; ``pose`` float64 (4, 4);
    ``p`` float32 and ``state`` int8 (rows, cols) of the window at ``params.origin_*``; ``rule`` the
    update of step 4 (its ``update`` on the cells with evidence).
    """
    w = depth_m.shape[1]
    rows, cols = p.shape
    d = depth_m.ravel()
    d64 = d.astype(np.float64)
    r = reliability.ravel().astype(np.float64)
    valid, low = valid_and_low(d64, r, params.range_min_m, params.range_max_m, params.tau_r)
    counts = frame_counts(valid, low)
    acc = valid & (r >= params.gate)
    accepted_out.ravel()[:] = np.where(acc, d, np.float32(0.0))

    idx = np.flatnonzero(acc)
    v, u = np.divmod(idx, w)
    dd = d64[idx]
    weight = r[idx] if params.use_weight else np.ones(idx.size, np.float64)
    xfs = (np.arange(w, dtype=np.float64) - params.cx) / params.fx
    yfs = (np.arange(depth_m.shape[0], dtype=np.float64) - params.cy) / params.fy
    x = xfs[u] * dd
    y = yfs[v] * dd
    z = dd
    t = pose
    wx = t[0, 0] * x + t[0, 1] * y + t[0, 2] * z + t[0, 3]
    wy = t[1, 0] * x + t[1, 1] * y + t[1, 2] * z + t[1, 3]
    wz = t[2, 0] * x + t[2, 1] * y + t[2, 2] * z + t[2, 3]
    rng2 = x * x + y * y + z * z
    cam_z = float(t[2, 3])
    if cam_z > 0.0 and params.floor_clip_z_m > -math.inf:
        # a mirror image below the floor: back along the ray to where it meets the floor (z = 0)
        mirror = wz < params.floor_clip_z_m
        s = np.where(mirror, cam_z / (cam_z - np.where(mirror, wz, -1.0)), 1.0)
        wx = np.where(mirror, t[0, 3] + (wx - t[0, 3]) * s, wx)
        wy = np.where(mirror, t[1, 3] + (wy - t[1, 3]) * s, wy)
        wz = np.where(mirror, 0.0, wz)
        rng2 = np.where(mirror, rng2 * (s * s), rng2)
    inv_res = 1.0 / params.resolution_m
    mark_r2 = params.mark_range_m * params.mark_range_m
    clear_r2 = params.clear_range_m * params.clear_range_m
    col = np.floor(wx * inv_res).astype(np.int64) - params.origin_ix
    row = np.floor(wy * inv_res).astype(np.int64) - params.origin_iy
    inside = (row >= 0) & (row < rows) & (col >= 0) & (col < cols)
    below_top = wz <= params.z_max_m
    in_band = below_top & (wz >= params.z_min_m)
    obstacle = in_band & (rng2 <= mark_r2) & inside
    floor = (wz < params.z_min_m) & (rng2 <= clear_r2) & inside & params.floor_clears
    casts = below_top if params.floor_clears else in_band  # endpoints whose rays clear

    n_cells = rows * cols
    flat_cell = row * cols + col
    sum_w = np.bincount(flat_cell[obstacle], weights=weight[obstacle], minlength=n_cells).astype(np.float64)
    n_marks = np.bincount(flat_cell[obstacle], minlength=n_cells).astype(np.int64)
    has_floor = np.zeros(n_cells, bool)
    has_floor[flat_cell[floor]] = True

    # Ray targets: the endpoint cell (stop short) or the clip point at the clear range (clear it too).
    cam_x, cam_y = float(t[0, 3]), float(t[1, 3])
    cam_c = int(np.floor(cam_x * inv_res)) - params.origin_ix
    cam_r = int(np.floor(cam_y * inv_res)) - params.origin_iy
    near = rng2 <= clear_r2
    scale = params.clear_range_m / np.sqrt(np.where(near, 1.0, rng2))
    px = cam_x + (wx - cam_x) * scale
    py = cam_y + (wy - cam_y) * scale
    tcol = np.where(near, col, np.floor(px * inv_res).astype(np.int64) - params.origin_ix)
    trow = np.where(near, row, np.floor(py * inv_res).astype(np.int64) - params.origin_iy)
    # Unique target cells, inside the window or not (a ray to an outside target still crosses it);
    # a cell that holds an endpoint is traced stopping short even if a clipped ray also ends there.
    key = (trow[casts] + KEY_OFFSET) * KEY_BASE + (tcol[casts] + KEY_OFFSET)
    is_near = near[casts]
    end_keys = np.unique(key[is_near])
    clip_keys = np.setdiff1d(np.unique(key[~is_near]), end_keys)
    keys = np.concatenate([end_keys, clip_keys])
    tr = keys // KEY_BASE - KEY_OFFSET
    tc = keys % KEY_BASE - KEY_OFFSET
    inc = np.concatenate([np.zeros(end_keys.size, bool), np.ones(clip_keys.size, bool)])
    rr, cc = ray_cells(cam_r, cam_c, tr, tc, inc)
    ok = (rr >= 0) & (rr < rows) & (cc >= 0) & (cc < cols)
    ray_free = np.zeros(n_cells, bool)
    ray_free[rr[ok] * cols + cc[ok]] = True

    e, observed = paper_evidence(sum_w, n_marks, has_floor | ray_free)
    pf = p.ravel()
    pf[observed] = run_rule(rule, pf[observed], e[observed], params.lambda_)
    apply_hysteresis(p, state, observed.reshape(rows, cols), params.t_on, params.t_off)
    return counts
