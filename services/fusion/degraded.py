"""Degraded sensing mode (paper Discussion C): a per-frame ratio, EMA-smoothed, with on/off hysteresis.

Two triggers give the frame's ratio (``degraded.trigger``); both are pure functions of the frame:

``image`` (the original rule, Discussion C; ``trigger=image on_ratio=0.5 off_ratio=0.35
release_frames=0`` restores it): ratio = (pixels with R < tau_R) / denominator. With ``denominator =
"valid"`` that is the share of *valid* pixels (depth in the sensor range) whose reliability is below
tau_R; with ``"all"`` the denominator is every pixel and holes count as low reliability when the
estimator gives them R < tau_R. A frame with no valid pixel at all counts as ratio 1.0.

``path`` (``path_gated_ratio``; the default since it was measured in closed loop): the share of the
map cells on the robot's path ahead that this frame put obstacle evidence in *only* through pixels the
gate rejects. The path is a rectangle on the floor ahead of the camera, ``path_length_m`` long along
the camera's heading and ``2 path_half_width_m`` wide, in the fusion grid's cells. A valid pixel whose 3-D point lies in the height band over the path
is obstacle evidence for its cell; the cell counts when every such pixel of this frame has R < tau_R
(the depth says "something is in my way", the estimator says "do not believe it"), and the ratio is
the number of such cells over the path's cells. A frame with no valid pixel counts as 1.0.
So the mode is on where slowing down can matter (an unconfirmed obstacle within stopping distance
plus margin) and stays off when wrong depth lies beside the path or the estimator vouches for it.

Either ratio is EMA-smoothed (s <- alpha ratio + (1 - alpha) s, the first frame sets s = ratio); the
mode turns on when s >= on_ratio and off once s has stayed below off_ratio for more than
``release_frames`` consecutive frames (0: the first frame below turns it off). The release delay
keeps a flickering ratio from starting a new slow-down episode (and its re-observation pause) at
every flicker. How the path trigger was chosen and what it does in closed loop: docs/degraded-mode.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numba
import numpy as np
import numpy.typing as npt

from glareguard.camera import Intrinsics
from glareguard.services.fusion.projection import check_camera_pose, check_depth_and_reliability
from glareguard.services.fusion.settings import DegradedSettings, FusionSettings

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]


@dataclass(frozen=True)
class DegradedStatus:
    """This frame's raw ratio, the smoothed ratio and the mode."""

    ratio: float
    smoothed: float
    degraded: bool


@dataclass(frozen=True)
class PathCounts:
    """One frame's path evidence: path cells, cells with only rejected obstacle evidence, valid pixels."""

    n_path_cells: int
    n_gated_only: int
    n_gated_cells: int
    n_accepted_cells: int
    n_valid: int

    @property
    def ratio(self) -> float:
        """n_gated_only / n_path_cells in [0, 1]; 1.0 when the frame had no valid pixel."""
        if self.n_valid == 0:
            return 1.0
        return min(1.0, self.n_gated_only / self.n_path_cells)


@lru_cache(maxsize=16)
def _ray_factors(
    height: int, width: int, step: int, fx: float, fy: float, cx: float, cy: float
) -> tuple[F64, F64]:
    """(x / z, y / z) of the optical rays of the pixel centres kept at ``step`` (columns, rows)."""
    xf = (np.arange(0, width, step, dtype=np.float64) - cx) / fx
    yf = (np.arange(0, height, step, dtype=np.float64) - cy) / fy
    xf.setflags(write=False)
    yf.setflags(write=False)
    return xf, yf


def pixel_step(width: int, max_width_px: int) -> int:
    """Column / row stride that keeps at most ``max_width_px`` columns (1 when the frame is narrower)."""
    return max(1, math.ceil(width / max_width_px))


def path_counts(
    depth_m: F32,
    reliability: F32,
    T_world_camera: F64,
    intrinsics: Intrinsics,
    settings: FusionSettings,
    check: bool = True,
) -> PathCounts:
    """The path trigger's counts for one frame (see the module docstring).

    ``depth_m`` float32 (H, W) metres, 0 = no measurement; ``reliability`` float32 (H, W) in [0, 1];
    ``T_world_camera`` float64 (4, 4) rigid. ``check=False`` skips the input checks (the engine has
    done them); otherwise bad input raises ``InputError``. The frame is subsampled to at most
    ``degraded.path_max_width_px`` columns (same stride for rows) so the counts do not depend on the
    camera's resolution. A camera whose optical axis is vertical has no heading: no cell is on its path.
    """
    if check:
        depth_m, reliability = check_depth_and_reliability(depth_m, reliability, intrinsics)
        T_world_camera = check_camera_pose(T_world_camera)
    cfg = settings.degraded
    res = settings.grid.resolution_m
    n_path = max(1, round(cfg.path_length_m / res)) * max(1, round(2.0 * cfg.path_half_width_m / res))
    h, w = depth_m.shape
    step = pixel_step(w, cfg.path_max_width_px)
    xf, yf = _ray_factors(h, w, step, intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy)
    s = settings.sensor
    t = np.ascontiguousarray(T_world_camera, dtype=np.float64)
    hx, hy = float(t[0, 2]), float(t[1, 2])
    norm = math.hypot(hx, hy)
    heading = norm >= 1e-6
    if heading:
        hx, hy = hx / norm, hy / norm
    band = settings.band
    reach = _reach_m(t, norm, settings)
    n_valid, n_only, n_gated, n_accepted = _path_kernel(
        depth_m,
        reliability,
        step,
        xf,
        yf,
        t,
        heading,
        hx,
        hy,
        # numpy compared the float32 frame with these in float32 (NEP 50): so does the kernel
        np.float32(s.range_min_m),
        np.float32(s.range_max_m),
        np.float32(reach * 1.001 + 1e-3),
        np.float32(settings.rgf.tau_r),
        band.z_min_m,
        band.z_max_m,
        cfg.path_length_m,
        cfg.path_half_width_m,
        res,
    )
    if n_valid == 0 or not heading:
        return PathCounts(n_path, 0, 0, 0, n_valid)
    return PathCounts(n_path, n_only, n_gated, n_accepted, n_valid)


def _reach_m(t: F64, norm: float, settings: FusionSettings) -> float:
    """The deepest depth a pixel on the path can have: depth is the point's offset along the optical axis
    a, and for a point on the path (horizontal offset at most the path's far corner, height in the band)
    a . p <= |p_xy| |a_xy| + a_z (z - z_cam). Most pixels are deeper and end there."""
    cfg, band = settings.degraded, settings.band
    a_z = float(t[2, 2])
    lowest = a_z * (band.z_min_m - float(t[2, 3]))
    highest = a_z * (band.z_max_m - float(t[2, 3]))
    return math.hypot(cfg.path_length_m, cfg.path_half_width_m) * norm + max(highest, lowest)


@numba.njit(cache=True, nogil=True)
def _path_kernel(
    depth: F32,
    rel: F32,
    step: int,
    xf: F64,
    yf: F64,
    t: F64,
    heading: bool,
    hx: float,
    hy: float,
    range_min: np.float32,
    range_max: np.float32,
    reach: np.float32,
    tau_r: np.float32,
    z_min: float,
    z_max: float,
    length: float,
    half_width: float,
    res: float,
) -> tuple[int, int, int, int]:  # pragma: no cover - compiled
    # (valid pixels, cells with only gated evidence, cells with gated, cells with accepted evidence)
    # on every step-th pixel of every step-th row, in path_counts_numpy's float64 operations
    gated = {np.int64(0)}
    gated.clear()
    accepted = {np.int64(0)}
    accepted.clear()
    c0x = math.floor(t[0, 3] / res)
    c0y = math.floor(t[1, 3] / res)
    n_valid = 0
    for i in range(yf.shape[0]):
        v = i * step
        for j in range(xf.shape[0]):
            u = j * step
            d32 = depth[v, u]
            if not ((d32 >= range_min) & (d32 <= range_max)):
                continue
            n_valid += 1
            if not heading or d32 > reach:
                continue
            z = np.float64(d32)
            x = xf[j] * z
            y = yf[i] * z
            wz = t[2, 0] * x + t[2, 1] * y + t[2, 2] * z + t[2, 3]
            dx = t[0, 0] * x + t[0, 1] * y + t[0, 2] * z
            dy = t[1, 0] * x + t[1, 1] * y + t[1, 2] * z
            ahead = dx * hx + dy * hy
            side = dy * hx - dx * hy
            if not (
                wz >= z_min and wz <= z_max and ahead >= 0.0 and ahead <= length and abs(side) <= half_width
            ):
                continue
            ix = np.int64(math.floor((dx + t[0, 3]) / res))
            iy = np.int64(math.floor((dy + t[1, 3]) / res))
            key = (iy - c0y + (1 << 19)) * (1 << 20) + (ix - c0x + (1 << 19))
            if rel[v, u] < tau_r:
                gated.add(key)
            else:
                accepted.add(key)
    n_only = 0
    for key in gated:
        if key not in accepted:
            n_only += 1
    return n_valid, n_only, len(gated), len(accepted)


def path_counts_numpy(
    depth_m: F32,
    reliability: F32,
    T_world_camera: F64,
    intrinsics: Intrinsics,
    settings: FusionSettings,
) -> PathCounts:
    """``path_counts`` in plain numpy (no input checks): the reference the compiled kernel must match."""
    cfg = settings.degraded
    res = settings.grid.resolution_m
    n_path = max(1, round(cfg.path_length_m / res)) * max(1, round(2.0 * cfg.path_half_width_m / res))
    h, w = depth_m.shape
    step = pixel_step(w, cfg.path_max_width_px)
    xf, yf = _ray_factors(h, w, step, intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy)
    d = depth_m[::step, ::step]
    s = settings.sensor
    valid = (d >= s.range_min_m) & (d <= s.range_max_m)
    n_valid = int(np.count_nonzero(valid))
    t = T_world_camera
    hx, hy = float(t[0, 2]), float(t[1, 2])
    norm = math.hypot(hx, hy)
    if n_valid == 0 or norm < 1e-6:
        return PathCounts(n_path, 0, 0, 0, n_valid)
    hx, hy = hx / norm, hy / norm
    band = settings.band
    reach = _reach_m(t, norm, settings)
    rows, cols = np.nonzero(valid & (d <= np.float32(reach * 1.001 + 1e-3)))
    z = d[rows, cols].astype(np.float64)
    x = xf[cols] * z
    y = yf[rows] * z
    wz = t[2, 0] * x + t[2, 1] * y + t[2, 2] * z + t[2, 3]
    dx = t[0, 0] * x + t[0, 1] * y + t[0, 2] * z
    dy = t[1, 0] * x + t[1, 1] * y + t[1, 2] * z
    ahead = dx * hx + dy * hy
    side = dy * hx - dx * hy
    on_path = (
        (wz >= band.z_min_m)
        & (wz <= band.z_max_m)
        & (ahead >= 0.0)
        & (ahead <= cfg.path_length_m)
        & (np.abs(side) <= cfg.path_half_width_m)
    )
    if not on_path.any():
        return PathCounts(n_path, 0, 0, 0, n_valid)
    ix = np.floor((dx[on_path] + t[0, 3]) / res).astype(np.int64)
    iy = np.floor((dy[on_path] + t[1, 3]) / res).astype(np.int64)
    # One key per world cell: the path spans a few metres, so (iy, ix) relative to the camera's cell
    # fit easily in a 2^20 x 2^20 block.
    c0x, c0y = math.floor(t[0, 3] / res), math.floor(t[1, 3] / res)
    key = (iy - c0y + (1 << 19)) * (1 << 20) + (ix - c0x + (1 << 19))
    r = reliability[::step, ::step][rows, cols][on_path]
    low = r < settings.rgf.tau_r
    gated = np.unique(key[low])
    accepted = np.unique(key[~low])
    only = np.setdiff1d(gated, accepted, assume_unique=True)
    return PathCounts(n_path, int(only.size), int(gated.size), int(accepted.size), n_valid)


def path_gated_ratio(
    depth_m: F32,
    reliability: F32,
    T_world_camera: F64,
    intrinsics: Intrinsics,
    settings: FusionSettings,
    check: bool = True,
) -> float:
    """The ``path`` trigger's ratio of one frame: ``path_counts(...).ratio``."""
    return path_counts(depth_m, reliability, T_world_camera, intrinsics, settings, check).ratio


class DegradedMonitor:
    """Stateful smoother of the frame's ratio; ``update`` once per frame."""

    def __init__(self, cfg: DegradedSettings) -> None:
        self.cfg = cfg
        self.smoothed: float | None = None
        self.degraded = False
        self._below = 0  # consecutive frames with the smoothed ratio below off_ratio while on

    def ratio(self, n_low_valid: int, n_valid: int, n_low_all: int, n_pixels: int) -> float:
        """The ``image`` trigger's ratio for the configured denominator."""
        if self.cfg.denominator == "all":
            return n_low_all / n_pixels if n_pixels else 1.0
        return n_low_valid / n_valid if n_valid else 1.0

    def update(self, ratio: float) -> DegradedStatus:
        """Fold one frame's ratio in and return the new status."""
        a = self.cfg.alpha
        self.smoothed = ratio if self.smoothed is None else a * ratio + (1.0 - a) * self.smoothed
        if self.degraded:
            self._below = self._below + 1 if self.smoothed < self.cfg.off_ratio else 0
            self.degraded = self._below <= self.cfg.release_frames
        else:
            self.degraded = self.smoothed >= self.cfg.on_ratio
        if not self.degraded:
            self._below = 0
        return DegradedStatus(ratio=ratio, smoothed=self.smoothed, degraded=self.degraded)

    def reset(self) -> None:
        """Forget the history."""
        self.smoothed = None
        self.degraded = False
        self._below = 0
