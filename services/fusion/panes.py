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
def _complete_kernel(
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
    out_depth: F32,
    out_rel: F32,
) -> int:
    h, w = depth.shape
    filled = 0
    for v in range(h):
        yf = (v - cy) / fy
        u = 0
        while u < w:
            d = np.float64(depth[v, u])
            good = d > 0.0 and d >= range_min and d <= range_max and rel[v, u] >= tau_r
            if good:
                u += 1
                continue
            # a run of unreliable pixels starts at u; its left anchor is u - 1
            u0 = u
            while u < w:
                d = np.float64(depth[v, u])
                if d > 0.0 and d >= range_min and d <= range_max and rel[v, u] >= tau_r:
                    break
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
            r_edge = min(rel[v, ua], rel[v, ub])
            for k in range(u0, u1 + 1):
                t = (k - ua) / (ub - ua)
                out_depth[v, k] = np.float32(1.0 / (ia + (ib - ia) * t))
                out_rel[v, k] = r_edge
            filled += n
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


def complete_panes(depth_m: F32, reliability: F32, pose: F64, params: PaneParams) -> tuple[F32, F32, int]:
    """(completed depth, completed reliability, pixels filled) of one frame.

    ``depth_m`` / ``reliability`` float32 (H, W) (metres, 0 = none; R in [0, 1]), ``pose`` float64
    (4, 4) camera to world; other shapes or dtypes raise ``InputError``. The inputs are not modified;
    the outputs are new arrays.
    """
    _check(depth_m, reliability, pose)
    out_d = depth_m.copy()
    out_r = reliability.copy()
    p = params
    n = _complete_kernel(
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
        out_d,
        out_r,
    )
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
