"""Integrators: turn one (filtered) frame into updates of the map's occupancy probability ``p`` and
hysteresis ``state`` layers. RGF (the weighted-and-gated kernel with its update rule; the baselines run
it with R = 1) and TSDF (a voxel column per cell, sliced into the same layers). Each owns its own layers
and scratch buffers and clears them in ``reset()``; the grid they live on re-centres them all."""

from __future__ import annotations

from typing import Protocol

import numpy as np
import numpy.typing as npt

from glareguard.camera import Intrinsics
from glareguard.services.fusion.baselines.tsdf import integrate_tsdf, slice_tsdf, voxel_layers
from glareguard.services.fusion.filters import range_gated
from glareguard.services.fusion.grid import RollingGrid
from glareguard.services.fusion.hysteresis import apply_hysteresis
from glareguard.services.fusion.kernels import rgf_frame_kernel
from glareguard.services.fusion.rgf import FrameCounts, FrameParams, frame_params, rgf_numpy
from glareguard.services.fusion.rules import KERNEL_EXTERNAL, UpdateRule, run_rule
from glareguard.services.fusion.settings import Backend, FusionSettings, RgfMode

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]


class Integrator(Protocol):
    def integrate(self, depth_m: F32, reliability: F32, pose: F64, accepted_m: F32) -> FrameCounts:
        """Fold one frame into the grid's ``p`` / ``state`` layers; writes the depth it accepted into
        ``accepted_m`` and returns the frame's pixel counts (valid, low-reliability)."""

    def reset(self) -> None: ...


class RgfIntegrator:
    """Reliability-guided fusion (``rgf.py``: Eq. 2-4 and the gate of ``mode``) with ``rule``."""

    def __init__(
        self,
        settings: FusionSettings,
        intrinsics: Intrinsics,
        grid: RollingGrid,
        mode: RgfMode,
        rule: UpdateRule,
        backend: Backend,
    ) -> None:
        self.settings = settings
        self.intrinsics = intrinsics
        self.grid = grid
        self.mode: RgfMode = mode
        self.rule = rule
        self.backend: Backend = backend
        self._p: F32 = grid.layers["p"]  # type: ignore[assignment]
        self._state: npt.NDArray[np.int8] = grid.layers["state"]  # type: ignore[assignment]
        # Per-frame scratch of the kernel (cleared by it each frame), not map state.
        self._sum_w: F64 = np.zeros(grid.shape, np.float64)
        self._n_ent: npt.NDArray[np.int32] = np.zeros(grid.shape, np.int32)
        self._flags: npt.NDArray[np.uint8] = np.zeros(grid.shape, np.uint8)
        # Kernel outputs for a rule the kernel does not run itself (KERNEL_EXTERNAL); all False between frames.
        self._evidence: F64 = np.zeros(grid.shape, np.float64)
        self._observed: npt.NDArray[np.bool_] = np.zeros(grid.shape, np.bool_)

    def _params(self, stride: int) -> FrameParams:
        k = self.intrinsics
        origin = (self.grid.origin_ix, self.grid.origin_iy)
        # pixel u' of the strided image is pixel s u' of the frame: (s u' - cx) / fx = (u' - cx/s) / (fx/s)
        s = float(stride)
        return frame_params(self.settings, k.fx / s, k.fy / s, k.cx / s, k.cy / s, origin, self.mode)

    def integrate(self, depth_m: F32, reliability: F32, pose: F64, accepted_m: F32) -> FrameCounts:
        stride = self.settings.rgf.pixel_stride
        if stride == 1:
            return self._integrate(depth_m, reliability, pose, accepted_m, 1)
        # Every stride-th pixel of every stride-th row (contiguous copies: the kernel's rows vectorise);
        # the other pixels were not fused, so they are not in the accepted depth either.
        sub = np.s_[::stride, ::stride]
        acc = np.zeros(depth_m[sub].shape, np.float32)
        counts = self._integrate(
            np.ascontiguousarray(depth_m[sub]), np.ascontiguousarray(reliability[sub]), pose, acc, stride
        )
        accepted_m[...] = 0.0
        accepted_m[sub] = acc
        return counts

    def _integrate(
        self, depth_m: F32, reliability: F32, pose: F64, accepted_m: F32, stride: int
    ) -> FrameCounts:
        prm = self._params(stride)
        if self.backend == "numpy":
            return rgf_numpy(depth_m, reliability, pose, prm, self._p, self._state, accepted_m, self.rule)
        n_valid, n_low_valid, n_low_all = rgf_frame_kernel(
            depth_m,
            reliability,
            pose,
            prm.fx,
            prm.fy,
            prm.cx,
            prm.cy,
            prm.range_min_m,
            prm.range_max_m,
            prm.z_min_m,
            prm.z_max_m,
            prm.floor_clip_z_m,
            prm.mark_range_m,
            prm.clear_range_m,
            prm.resolution_m,
            prm.origin_ix,
            prm.origin_iy,
            prm.gate,
            prm.use_weight,
            prm.lambda_,
            prm.t_on,
            prm.t_off,
            prm.tau_r,
            self._p,
            self._state,
            self._sum_w,
            self._n_ent,
            self._flags,
            accepted_m,
            self.rule.kernel_code,
            self._evidence,
            self._observed,
            prm.floor_clears,
        )
        if self.rule.kernel_code == KERNEL_EXTERNAL:
            self._external_update(prm)
        return FrameCounts(int(n_valid), int(n_low_valid), int(n_low_all), int(depth_m.size))

    def _external_update(self, prm: FrameParams) -> None:
        """Step 4 by a rule the kernel does not run: its ``update`` on the cells the kernel flagged."""
        observed = self._observed
        try:
            idx = np.flatnonzero(observed)
            pf = self._p.ravel()
            pf[idx] = run_rule(self.rule, pf[idx], self._evidence.ravel()[idx], prm.lambda_)
            apply_hysteresis(self._p, self._state, observed, prm.t_on, prm.t_off)
        finally:
            observed[...] = False

    def reset(self) -> None:
        self._observed[...] = False  # the map layers are the grid's: RollingGrid.reset clears them


class TsdfIntegrator:
    """The TSDF baseline: projective TSDF in a voxel column per cell, sliced into ``p`` / ``state``."""

    def __init__(self, settings: FusionSettings, intrinsics: Intrinsics, grid: RollingGrid) -> None:
        self.settings = settings
        self.intrinsics = intrinsics
        self.grid = grid
        b = settings.baselines
        nz = voxel_layers(settings.band.z_min_m, settings.band.z_max_m, b.tsdf_voxel_m)
        self._tsdf: F32 = grid.add_layer("tsdf", np.float32, 0.0, depth=nz)  # type: ignore[assignment]
        self._weight: F32 = grid.add_layer("weight", np.float32, 0.0, depth=nz)  # type: ignore[assignment]
        self._p: F32 = grid.layers["p"]  # type: ignore[assignment]
        self._state: npt.NDArray[np.int8] = grid.layers["state"]  # type: ignore[assignment]

    def integrate(self, depth_m: F32, reliability: F32, pose: F64, accepted_m: F32) -> FrameCounts:
        s = self.settings
        k = self.intrinsics
        b = s.baselines
        integrate_tsdf(
            depth_m,
            pose,
            k.fx,
            k.fy,
            k.cx,
            k.cy,
            s.sensor.range_min_m,
            s.sensor.range_max_m,
            s.ranges.mark_range_m,
            s.grid.resolution_m,
            self.grid.origin_ix,
            self.grid.origin_iy,
            s.band.z_min_m,
            b.tsdf_voxel_m,
            b.tsdf_truncation_m,
            b.tsdf_max_weight,
            self._tsdf,
            self._weight,
        )
        slice_tsdf(
            self._tsdf,
            self._weight,
            b.tsdf_voxel_m,
            s.hysteresis.t_on,
            s.hysteresis.t_off,
            self._p,
            self._state,
        )
        gated = range_gated(depth_m, s)
        accepted_m[...] = gated
        return FrameCounts(int(np.count_nonzero(gated)), 0, 0, int(depth_m.size))

    def reset(self) -> None:
        pass  # its layers are the grid's: RollingGrid.reset clears them
