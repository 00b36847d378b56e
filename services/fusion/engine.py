"""CostmapEngine: depth + reliability + pose -> Nav2 costmap, with RGF or one of the four baselines.

``update`` checks every input before it touches any state, so a bad frame raises ``InputError`` and
leaves the map exactly as it was. Then, per frame: the window re-centres on the robot (whole cells),
the method turns the frame into cell updates (RGF kernel, or a depth filter followed by the same
kernel with R = 1, or TSDF integration + slicing), hysteresis gives the occupancy state, Nav2
inflation gives the costs, and the low-reliability ratio feeds the degraded-mode monitor.

The per-cell update of ``drm_rgf`` is an ``UpdateRule`` (``rules.py``): ``rule=`` (a name in
``UPDATE_RULES`` or any ``UpdateRule``), else ``settings.rgf.rule``; the paper's Eq. 3 by default.
Baselines always use the paper's rule (they are the paper's baselines).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from glareguard.camera import Intrinsics
from glareguard.errors import InputError
from services.fusion.baselines.gating import UnitReliability
from services.fusion.baselines.median import median_filter_depth
from services.fusion.baselines.temporal import TemporalFilter
from services.fusion.baselines.tsdf import integrate_tsdf, slice_tsdf, voxel_layers
from services.fusion.degraded import DegradedMonitor
from services.fusion.grid import RollingGrid
from services.fusion.hysteresis import apply_hysteresis
from services.fusion.inflation import Inflater, inflate_numpy
from services.fusion.kernels import rgf_frame_kernel
from services.fusion.projection import check_camera_pose, check_depth, check_depth_and_reliability
from services.fusion.rgf import FrameCounts, FrameParams, frame_params, rgf_numpy
from services.fusion.rules import KERNEL_EXTERNAL, PAPER, UpdateRule, get_rule, run_rule
from services.fusion.settings import FusionSettings, RgfMode

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]

METHODS: tuple[str, ...] = (
    "drm_rgf",
    "validity_gating",
    "spatial_median",
    "temporal_rejection",
    "baseline_tsdf",
)
Backend = Literal["numba", "numpy"]


@dataclass(frozen=True)
class CostmapSnapshot:
    """The map after one update (arrays are copies the caller may keep).

    ``occupancy_prob`` float32 (rows, cols) in [0, 1], 0.5 = prior; ``state`` int8 (rows, cols):
    -1 unknown, 0 free, 1 occupied (hysteresis layer, before inflation); ``costs`` uint8 Nav2 codes
    after inflation; ``origin_xy_m`` world (x, y) of the outer corner of cell (0, 0); row = y, col = x.
    """

    occupancy_prob: F32
    state: npt.NDArray[np.int8]
    costs: npt.NDArray[np.uint8]
    origin_xy_m: tuple[float, float]
    resolution_m: float
    low_reliability_ratio: float
    smoothed_low_reliability_ratio: float
    degraded: bool
    method: str
    frame_index: int


def _check_robot_xy(robot_xy_m: object) -> tuple[float, float] | None:
    if robot_xy_m is None:
        return None
    try:
        x, y = (float(v) for v in robot_xy_m)  # type: ignore[attr-defined]
    except (TypeError, ValueError) as exc:
        raise InputError(f"robot_xy_m must be a pair of numbers (x, y), got {robot_xy_m!r}") from exc
    if not (math.isfinite(x) and math.isfinite(y)):
        raise InputError(f"robot_xy_m must be finite, got ({x}, {y})")
    return (x, y)


def _resolve_rule(method: str, settings: FusionSettings, rule: UpdateRule | str | None) -> UpdateRule:
    if method != "drm_rgf":
        if rule is not None and get_rule(rule) is not PAPER:
            raise InputError(f"update rules apply to drm_rgf only; method {method!r} uses the paper's rule")
        return PAPER
    resolved = get_rule(settings.rgf.rule if rule is None else rule)
    resolved.check(settings)
    return resolved


class CostmapEngine:
    """The fusion core. ``method`` is one of ``METHODS``; ``backend`` "numpy" runs the reference code.

    ``rule`` (drm_rgf only): the per-cell update rule, a name in ``rules.UPDATE_RULES`` or an
    ``UpdateRule``; ``None`` takes ``settings.rgf.rule`` ("paper", Eq. 3, by default). An unknown name,
    or a rule that cannot run with ``settings`` (``rate`` needs rgf.mode weighted_gate), raises
    ``InputError``.
    """

    def __init__(
        self,
        settings: FusionSettings,
        intrinsics: Intrinsics,
        method: str = "drm_rgf",
        backend: Backend = "numba",
        rule: UpdateRule | str | None = None,
    ) -> None:
        if method not in METHODS:
            raise InputError(f"unknown fusion method {method!r}; choose one of {', '.join(METHODS)}")
        if backend not in ("numba", "numpy"):
            raise InputError(f"unknown backend {backend!r}; choose 'numba' or 'numpy'")
        self._rule = _resolve_rule(method, settings, rule)
        self.settings = settings
        self.intrinsics = intrinsics
        self.method = method
        self.backend: Backend = backend
        cells = settings.grid.cells
        res = settings.grid.resolution_m
        self.grid = RollingGrid(cells, res)
        self._p: F32 = self.grid.add_layer("p", np.float32, 0.5)  # type: ignore[assignment]
        self._state: npt.NDArray[np.int8] = self.grid.add_layer("state", np.int8, -1)  # type: ignore[assignment]
        self._tsdf: F32 | None = None
        self._weight: F32 | None = None
        if method == "baseline_tsdf":
            b = settings.baselines
            nz = voxel_layers(settings.band.z_min_m, settings.band.z_max_m, b.tsdf_voxel_m)
            self._tsdf = self.grid.add_layer("tsdf", np.float32, 0.0, depth=nz)  # type: ignore[assignment]
            self._weight = self.grid.add_layer("weight", np.float32, 0.0, depth=nz)  # type: ignore[assignment]
        self._sum_w: F64 = np.zeros(self.grid.shape, np.float64)
        self._n_ent: npt.NDArray[np.int32] = np.zeros(self.grid.shape, np.int32)
        self._flags: npt.NDArray[np.uint8] = np.zeros(self.grid.shape, np.uint8)
        # Kernel outputs for a rule the kernel does not run itself (KERNEL_EXTERNAL); all False between frames.
        self._evidence: F64 = np.zeros(self.grid.shape, np.float64)
        self._observed: npt.NDArray[np.bool_] = np.zeros(self.grid.shape, np.bool_)
        self._costs: npt.NDArray[np.uint8] = np.full(self.grid.shape, 255, np.uint8)
        self._inflater = Inflater(res, settings.inflation)
        self._ones = UnitReliability(intrinsics.shape)
        b = settings.baselines
        self._temporal = TemporalFilter(
            intrinsics.shape,
            alpha=b.temporal_alpha,
            delta_m=b.temporal_delta / intrinsics.depth_scale,
            persistence_valid=b.temporal_persistence_valid,
            persistence_window=b.temporal_persistence_window,
        )
        self._degraded = DegradedMonitor(settings.degraded)
        self.last_accepted_depth_m: F32 = np.zeros(intrinsics.shape, np.float32)
        self.frame_index = 0
        self._started = False

    # -- public API -------------------------------------------------------------------------
    @property
    def rule(self) -> UpdateRule:
        """The per-cell update rule in use (``PAPER`` for the baselines)."""
        return self._rule

    def reset(self) -> None:
        """Forget the map, the baselines' per-pixel state and the degraded-mode history."""
        self.grid.reset()
        self._costs[...] = 255
        self._temporal.reset()
        self._degraded.reset()
        self.last_accepted_depth_m[...] = 0.0
        self.frame_index = 0
        self._started = False

    def update(
        self,
        depth_m: F32,
        T_world_camera: F64,
        reliability: F32 | None = None,
        robot_xy_m: tuple[float, float] | None = None,
        ungated: bool = False,
    ) -> CostmapSnapshot:
        """Fuse one frame and return the new snapshot; bad input raises ``InputError``, state untouched.

        ``depth_m`` float32 (H, W) metres, 0 = no measurement; ``T_world_camera`` float64 (4, 4) rigid;
        ``reliability`` float32 (H, W) in [0, 1], required for ``drm_rgf`` and ignored by baselines;
        ``robot_xy_m`` centre of the rolling window (default: the camera's x, y).

        ``ungated=True`` (drm_rgf only, ``reliability`` must be None): the frame has no reliability map.
        It is fused with R = 1 on every pixel (validity gating on the same map) and enters the
        degraded-mode ratio as fully unreliable (ratio 1.0): nothing in it was vouched for.
        """
        rel: F32
        if ungated:
            if self.method != "drm_rgf" or reliability is not None:
                raise InputError("ungated=True applies to drm_rgf frames without a reliability map")
            depth = check_depth(depth_m, self.intrinsics)
            rel = self._ones()
        elif self.method == "drm_rgf":
            if reliability is None:
                raise InputError("method drm_rgf needs a reliability map (float32 (H, W) in [0, 1])")
            depth, rel = check_depth_and_reliability(depth_m, reliability, self.intrinsics)
        else:
            depth = check_depth(depth_m, self.intrinsics)
            rel = self._ones()
        pose = check_camera_pose(T_world_camera)
        centre = _check_robot_xy(robot_xy_m)
        if centre is None:
            centre = (float(pose[0, 3]), float(pose[1, 3]))

        # From here on nothing can fail on the input: mutate state.
        self.grid.recenter(*centre)
        if self.method == "spatial_median":
            b = self.settings.baselines
            depth = median_filter_depth(depth, b.median_kernel, b.median_min_valid_fraction)
        elif self.method == "temporal_rejection":
            depth = self._temporal.apply(self._range_gated(depth))
        if self.method == "baseline_tsdf":
            counts = self._tsdf_update(depth, pose)
        else:
            counts = self._rgf_update(depth, rel, pose)
        costs = self._inflate()
        n_pixels = depth.size
        if ungated:
            ratio = 1.0
        else:
            ratio = self._degraded.ratio(counts.n_low_valid, counts.n_valid, counts.n_low_all, n_pixels)
        status = self._degraded.update(ratio)
        self.frame_index += 1
        return CostmapSnapshot(
            occupancy_prob=self._p.copy(),
            state=self._state.copy(),
            costs=costs.copy(),
            origin_xy_m=self.grid.origin_xy_m,
            resolution_m=self.grid.resolution_m,
            low_reliability_ratio=status.ratio,
            smoothed_low_reliability_ratio=status.smoothed,
            degraded=status.degraded,
            method=self.method,
            frame_index=self.frame_index,
        )

    # -- internals --------------------------------------------------------------------------
    def _mode(self) -> RgfMode:
        return self.settings.rgf.mode if self.method == "drm_rgf" else "weighted_gate"

    def _params(self) -> FrameParams:
        k = self.intrinsics
        return frame_params(
            self.settings, k.fx, k.fy, k.cx, k.cy, (self.grid.origin_ix, self.grid.origin_iy), self._mode()
        )

    def _range_gated(self, depth: F32) -> F32:
        s = self.settings.sensor
        d64 = depth.astype(np.float64)
        ok = (d64 >= s.range_min_m) & (d64 <= s.range_max_m)
        return np.where(ok, depth, np.float32(0.0)).astype(np.float32)

    def _rgf_update(self, depth: F32, rel: F32, pose: F64) -> FrameCounts:
        prm = self._params()
        if self.backend == "numpy":
            return rgf_numpy(
                depth, rel, pose, prm, self._p, self._state, self.last_accepted_depth_m, self._rule
            )
        n_valid, n_low_valid, n_low_all = rgf_frame_kernel(
            depth,
            rel,
            pose,
            prm.fx,
            prm.fy,
            prm.cx,
            prm.cy,
            prm.range_min_m,
            prm.range_max_m,
            prm.z_min_m,
            prm.z_max_m,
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
            self.last_accepted_depth_m,
            self._rule.kernel_code,
            self._evidence,
            self._observed,
        )
        if self._rule.kernel_code == KERNEL_EXTERNAL:
            self._external_update(prm)
        return FrameCounts(int(n_valid), int(n_low_valid), int(n_low_all))

    def _external_update(self, prm: FrameParams) -> None:
        """Step 4 by a rule the kernel does not run: its ``update`` on the cells the kernel flagged."""
        observed = self._observed
        try:
            idx = np.flatnonzero(observed)
            pf = self._p.ravel()
            pf[idx] = run_rule(self._rule, pf[idx], self._evidence.ravel()[idx], prm.lambda_)
            apply_hysteresis(self._p, self._state, observed, prm.t_on, prm.t_off)
        finally:
            observed[...] = False

    def _tsdf_update(self, depth: F32, pose: F64) -> FrameCounts:
        assert self._tsdf is not None and self._weight is not None
        s = self.settings
        k = self.intrinsics
        b = s.baselines
        integrate_tsdf(
            depth,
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
        gated = self._range_gated(depth)
        self.last_accepted_depth_m[...] = gated
        n_valid = int(np.count_nonzero(gated))
        return FrameCounts(n_valid, 0, 0)

    def _inflate(self) -> npt.NDArray[np.uint8]:
        if self.backend == "numpy":
            self._costs[...] = inflate_numpy(self._state, self.grid.resolution_m, self.settings.inflation)
        else:
            self._inflater.inflate(self._state, self._costs)
        return self._costs
