"""Pane completion: see-through and low-reliability returns between two reliable edges become the pane.

The RGF gate (``rgf.py`` step 1) drops every pixel with R < tau_R: it neither marks nor clears. That is
right for a glare spike, and wrong for a glass pane: the pattern passes through clean glass (the pixel
reads the wall behind, too far) or comes back weak (a hole, or the pane's own depth with a low R), so a
pane bounded by reliable frames or mullions never enters the map and the robot drives into it. Nav2's
obstacle layer has the same blind spot; a glass detector that treats a pane as a depth basin between
its edges (limit-case/ros2) publishes the pane as obstacles. This module is that idea, with
reliability deciding what counts as an edge and what as the basin.

Per image row, a *run* is a maximal stretch of pixels that are not reliable (hole, out of range, or
R < tau_R), with a reliable valid pixel (R >= tau_R) on each side: the *anchors* a (left) and b (right).
The run is taken for a planar surface spanning the anchors when

* both anchors are obstacles: their world height is inside the band [z_min_m, z_max_m] (a run between
  two floor points is a hole in the floor, not a pane);
* the anchors are at most ``max_span_m`` apart in 3-D and the run is ``min_run_px`` .. ``max_run_px``
  pixels long;
* the run's pixels agree with a surface there: at least ``min_support`` of them are valid and *at or
  behind* the plane through the anchors (a pane return, or see-through depth), and at most
  ``max_in_front`` of them are valid and in front of it (something nearer than the plane is not a pane
  hiding behind its frame). A hole supports nothing either way.

The plane between the anchors is interpolated in inverse depth, which is affine in the image column for
any plane, so the completed depth of pixel u is exact for a flat pane. Every pixel of an accepted run
gets that depth and the reliability min(R_a, R_b): the edges vouch for the pane, so the RGF kernel marks
the pane's cells (in the band) and clears only the space in front of it, and see-through depth no
longer clears the cells behind the glass.

The completed frame only feeds the map. The degraded-mode ratio and the path trigger read the frame as
measured (the pane's pixels stay unreliable there), so a view full of glass still slows the robot.
``complete_panes`` is pure (numpy in, numpy out); ``complete_panes_numpy`` is its plain-numpy
reference, tested to give the same arrays.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numba
import numpy as np
import numpy.typing as npt

from glareguard.errors import InputError

if TYPE_CHECKING:
    from glareguard.camera import Intrinsics
    from glareguard.services.fusion.settings import FusionSettings

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]


@dataclass(frozen=True)
class PaneParams:
    """The per-frame constants of pane completion (plain numbers for the numba kernel)."""

    fx: float
    fy: float
    cx: float
    cy: float
    range_min_m: float
    range_max_m: float
    z_min_m: float
    z_max_m: float
    tau_r: float
    min_run_px: int
    max_run_px: int
    max_span_m: float
    plane_tolerance: float  # relative: |d - d_plane| <= tol * d_plane is "on the plane"
    min_support: float
    max_in_front: float


def pane_params(settings: FusionSettings, intrinsics: Intrinsics) -> PaneParams:
    """The pane constants of ``settings.panes`` for one camera (the gate is ``rgf.tau_r``)."""
    ps = settings.panes
    return PaneParams(
        fx=intrinsics.fx,
        fy=intrinsics.fy,
        cx=intrinsics.cx,
        cy=intrinsics.cy,
        range_min_m=settings.sensor.range_min_m,
        range_max_m=settings.sensor.range_max_m,
        z_min_m=settings.band.z_min_m,
        z_max_m=settings.band.z_max_m,
        tau_r=settings.rgf.tau_r,
        min_run_px=ps.min_run_px,
        max_run_px=max(ps.min_run_px, int(ps.max_run_fraction * intrinsics.width)),
        max_span_m=ps.max_span_m,
        plane_tolerance=ps.plane_tolerance,
        min_support=ps.min_support,
        max_in_front=ps.max_in_front,
    )


@numba.njit(cache=True, nogil=True)
def _find_runs(
    depth: F32,
    rel: F32,
    pose: F64,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    range_min: float,
    range_max: float,
    z_min: float,
    z_max: float,
    tau_r: float,
    min_run: int,
    max_run: int,
    max_span: float,
    tol: float,
    min_support: float,
    max_in_front: float,
    runs: npt.NDArray[np.int32],
) -> int:
    """Write (row, left anchor, right anchor) of every accepted run into ``runs``; return their number."""
    h, w = depth.shape
    n_runs = 0
    good = np.empty(w, np.bool_)
    for v in range(h):
        # branch-free (vectorisable) pass first: the scan below then reads one byte per pixel
        for u in range(w):
            d = np.float64(depth[v, u])
            good[u] = (d > 0.0) & (d >= range_min) & (d <= range_max) & (rel[v, u] >= tau_r)
        yf = (v - cy) / fy
        u = 0
        while u < w:
            if good[u]:
                u += 1
                continue
            # a run of unreliable pixels starts at u; its left anchor is u - 1
            u0 = u
            while u < w and not good[u]:
                u += 1
            u1 = u - 1  # last pixel of the run; u is the right anchor (or w: none)
            n = u1 - u0 + 1
            if u0 == 0 or u >= w or n < min_run or n > max_run:
                continue
            ua, ub = u0 - 1, u
            da = np.float64(depth[v, ua])
            db = np.float64(depth[v, ub])
            xa, ya = (ua - cx) / fx * da, yf * da
            xb, yb = (ub - cx) / fx * db, yf * db
            za_w = pose[2, 0] * xa + pose[2, 1] * ya + pose[2, 2] * da + pose[2, 3]
            zb_w = pose[2, 0] * xb + pose[2, 1] * yb + pose[2, 2] * db + pose[2, 3]
            if za_w < z_min or za_w > z_max or zb_w < z_min or zb_w > z_max:
                continue
            span2 = (xa - xb) ** 2 + (ya - yb) ** 2 + (da - db) ** 2
            if span2 > max_span * max_span:
                continue
            ia, ib = 1.0 / da, 1.0 / db
            support = 0
            in_front = 0
            for k in range(u0, u1 + 1):
                t = (k - ua) / (ub - ua)
                dp = 1.0 / (ia + (ib - ia) * t)
                dk = np.float64(depth[v, k])
                if dk > 0.0 and dk >= range_min and dk <= range_max:
                    if dk >= dp * (1.0 - tol):
                        support += 1
                    else:
                        in_front += 1
            if support < min_support * n or in_front > max_in_front * n:
                continue
            runs[n_runs, 0] = v
            runs[n_runs, 1] = ua
            runs[n_runs, 2] = ub
            n_runs += 1
    return n_runs


@numba.njit(cache=True, nogil=True)
def _fill_runs(
    depth: F32, rel: F32, runs: npt.NDArray[np.int32], n_runs: int, out_depth: F32, out_rel: F32
) -> int:
    """Give each run's pixels the plane through its anchors and min(R_a, R_b); return pixels filled."""
    filled = 0
    for i in range(n_runs):
        v, ua, ub = runs[i, 0], runs[i, 1], runs[i, 2]
        ia = 1.0 / np.float64(depth[v, ua])
        ib = 1.0 / np.float64(depth[v, ub])
        r_edge = min(rel[v, ua], rel[v, ub])
        for k in range(ua + 1, ub):
            t = (k - ua) / (ub - ua)
            out_depth[v, k] = np.float32(1.0 / (ia + (ib - ia) * t))
            out_rel[v, k] = r_edge
        filled += ub - ua - 1
    return filled


def _check(depth_m: object, reliability: object, pose: object) -> None:
    for name, arr in (("depth", depth_m), ("reliability", reliability)):
        if not isinstance(arr, np.ndarray) or arr.dtype != np.float32 or arr.ndim != 2:
            raise InputError(f"pane completion: {name} must be a float32 (H, W) array")
    assert isinstance(depth_m, np.ndarray) and isinstance(reliability, np.ndarray)
    if depth_m.shape != reliability.shape:
        raise InputError(f"pane completion: depth {depth_m.shape} and reliability {reliability.shape} differ")
    if not isinstance(pose, np.ndarray) or pose.shape != (4, 4) or pose.dtype != np.float64:
        raise InputError("pane completion: the pose must be a float64 (4, 4) array")


class PaneScratch:
    """Buffers ``complete_panes`` reuses from frame to frame for one frame shape (H, W).

    A fresh 848x480 output pair per frame costs more than the kernel when the allocator hands back
    untouched pages, so an engine keeps one of these per camera.
    """

    def __init__(self, shape: tuple[int, int]) -> None:
        h, w = shape
        self.shape = shape
        # runs of a row are separated by their anchors: at most w // 2 per row
        self.runs: npt.NDArray[np.int32] = np.empty((h * (w // 2 + 1), 3), np.int32)
        self.depth_m: F32 = np.empty(shape, np.float32)
        self.reliability: F32 = np.empty(shape, np.float32)


def complete_panes(
    depth_m: F32, reliability: F32, pose: F64, params: PaneParams, scratch: PaneScratch | None = None
) -> tuple[F32, F32, int]:
    """(completed depth, completed reliability, pixels filled) of one frame.

    ``depth_m`` / ``reliability`` float32 (H, W) (metres, 0 = none; R in [0, 1]), ``pose`` float64
    (4, 4) camera to world; other shapes or dtypes raise ``InputError``. The inputs are not modified.
    When no run is filled the inputs themselves come back. Otherwise the outputs are new arrays, or,
    with ``scratch`` (same shape, else ``InputError``), its buffers, overwritten by the next call.
    """
    _check(depth_m, reliability, pose)
    if scratch is None:
        scratch = PaneScratch(depth_m.shape)
    elif scratch.shape != depth_m.shape:
        raise InputError(f"pane completion: scratch is for {scratch.shape}, the frame is {depth_m.shape}")
    p = params
    n_runs = _find_runs(
        depth_m,
        reliability,
        pose,
        p.fx,
        p.fy,
        p.cx,
        p.cy,
        p.range_min_m,
        p.range_max_m,
        p.z_min_m,
        p.z_max_m,
        p.tau_r,
        p.min_run_px,
        p.max_run_px,
        p.max_span_m,
        p.plane_tolerance,
        p.min_support,
        p.max_in_front,
        scratch.runs,
    )
    if n_runs == 0:
        return depth_m, reliability, 0
    out_d, out_r = scratch.depth_m, scratch.reliability
    np.copyto(out_d, depth_m)
    np.copyto(out_r, reliability)
    n = _fill_runs(depth_m, reliability, scratch.runs, n_runs, out_d, out_r)
    return out_d, out_r, int(n)


def complete_panes_numpy(
    depth_m: F32, reliability: F32, pose: F64, params: PaneParams
) -> tuple[F32, F32, int]:
    """The plain-numpy reference of ``complete_panes`` (same rule, same float arithmetic)."""
    _check(depth_m, reliability, pose)
    p = params
    d64 = depth_m.astype(np.float64)
    valid = (d64 > 0.0) & (d64 >= p.range_min_m) & (d64 <= p.range_max_m)
    good = valid & (reliability.astype(np.float64) >= p.tau_r)  # float64, as the kernel compares
    out_d = depth_m.copy()
    out_r = reliability.copy()
    filled = 0
    for v in range(depth_m.shape[0]):
        row_good = good[v]
        # run boundaries: where goodness changes
        edges = np.flatnonzero(np.diff(row_good.astype(np.int8)))
        starts = [int(e) + 1 for e in edges if not row_good[e + 1]]
        for u0 in starts:
            if u0 == 0:
                continue
            rest = np.flatnonzero(row_good[u0:])
            if rest.size == 0:
                continue
            ub = u0 + int(rest[0])
            u1, ua, n = ub - 1, int(u0) - 1, int(ub - u0)
            if n < p.min_run_px or n > p.max_run_px:
                continue
            yf = (v - p.cy) / p.fy
            da, db = d64[v, ua], d64[v, ub]
            pa = np.array([(ua - p.cx) / p.fx * da, yf * da, da])
            pb = np.array([(ub - p.cx) / p.fx * db, yf * db, db])
            za_w = pose[2, 0] * pa[0] + pose[2, 1] * pa[1] + pose[2, 2] * pa[2] + pose[2, 3]
            zb_w = pose[2, 0] * pb[0] + pose[2, 1] * pb[1] + pose[2, 2] * pb[2] + pose[2, 3]
            if not (p.z_min_m <= za_w <= p.z_max_m and p.z_min_m <= zb_w <= p.z_max_m):
                continue
            if float(((pa - pb) ** 2).sum()) > p.max_span_m * p.max_span_m:
                continue
            ia, ib = 1.0 / da, 1.0 / db
            ks = np.arange(u0, u1 + 1)
            t = (ks - ua) / (ub - ua)
            dp = 1.0 / (ia + (ib - ia) * t)
            dk = d64[v, u0 : u1 + 1]
            vk = valid[v, u0 : u1 + 1]
            support = int((vk & (dk >= dp * (1.0 - p.plane_tolerance))).sum())
            in_front = int(vk.sum()) - support
            if support < p.min_support * n or in_front > p.max_in_front * n:
                continue
            out_d[v, u0 : u1 + 1] = dp.astype(np.float32)
            out_r[v, u0 : u1 + 1] = min(reliability[v, ua], reliability[v, ub])
            filled += n
    return out_d, out_r, filled
