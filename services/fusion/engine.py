"""CostmapEngine: depth + reliability + pose -> Nav2 costmap, with RGF or one of the four baselines.

``update`` checks every input before it touches any state, so a bad frame raises ``InputError`` and
leaves the map exactly as it was. Then, per frame: the window re-centres on the robot (whole cells),
the method turns the frame into cell updates (RGF kernel, or a depth filter followed by the same
kernel with R = 1, or TSDF integration + slicing), hysteresis gives the occupancy state, Nav2
inflation gives the costs, and the low-reliability ratio feeds the degraded-mode monitor.

The per-cell update of ``drm_rgf`` is an ``UpdateRule`` (``rules.py``): ``rule=`` (a name in
``UPDATE_RULES`` or any ``UpdateRule``), else ``settings.rgf.rule``; the paper's Eq. 3 by default.
Baselines always use the paper's rule (they are the paper's baselines).

Several cameras, one costmap (``add_camera``): every camera of a rig has its own intrinsics, depth
filter, integrator scratch and accepted-depth buffer, and all of them write the same grid layers, the
same inflation and the same degraded-mode monitor, with the same rules as one camera. The window
follows the first camera (the one the engine was built with) so that frames of the other cameras,
a few centimetres away, do not shift it back and forth; a camera's frame re-centres on its own
position only until the first camera has been seen. An engine that never had a camera added runs
exactly as before.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
import numpy.typing as npt

from glareguard.camera import Intrinsics
from glareguard.errors import InputError
from glareguard.services.fusion.baselines.gating import UnitReliability
from glareguard.services.fusion.degraded import DegradedMonitor, path_gated_ratio
from glareguard.services.fusion.filters import DepthFilter, PassThrough, SpatialMedian, TemporalRejection
from glareguard.services.fusion.grid import RollingGrid
from glareguard.services.fusion.inflation import Inflater, inflate_numpy
from glareguard.services.fusion.integrators import Integrator, RgfIntegrator, TsdfIntegrator
from glareguard.services.fusion.panes import (
    PaneParams,
    PaneScratch,
    complete_panes,
    complete_panes_numpy,
    pane_params,
)
from glareguard.services.fusion.projection import check_camera_pose, check_depth, check_depth_and_reliability
from glareguard.services.fusion.rgf import frame_counts, valid_and_low
from glareguard.services.fusion.rules import PAPER, UpdateRule, get_rule
from glareguard.services.fusion.settings import Backend, FusionSettings, Method, RgfMode

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]

FilterKind = Literal["none", "median", "temporal"]
IntegratorKind = Literal["rgf", "tsdf"]


@dataclass
class _Camera:
    """What one camera of the rig owns in the engine; the map layers are the grid's, shared."""

    intrinsics: Intrinsics
    filter: DepthFilter
    integrator: Integrator
    ones: UnitReliability
    last_accepted_depth_m: F32
    panes: PaneParams | None  # pane completion before the integrator (drm_rgf with panes.enabled)
    pane_scratch: PaneScratch | None  # its buffers, reused frame to frame (None without panes)


@dataclass(frozen=True)
class MethodSpec:
    """A method is a depth filter followed by an integrator; only ``drm_rgf`` reads reliability maps
    (the baselines run the RGF kernel with R = 1, the paper's rule and the weighted-and-gated mode)."""

    filter: FilterKind
    integrator: IntegratorKind
    uses_reliability: bool


METHOD_TABLE: dict[str, MethodSpec] = {
    "drm_rgf": MethodSpec("none", "rgf", True),
    "validity_gating": MethodSpec("none", "rgf", False),
    "spatial_median": MethodSpec("median", "rgf", False),
    "temporal_rejection": MethodSpec("temporal", "rgf", False),
    "baseline_tsdf": MethodSpec("none", "tsdf", False),
}
METHODS: tuple[str, ...] = tuple(METHOD_TABLE)
assert set(METHODS) == set(get_args(Method)), "the method table and the Method type must agree"


def make_filter(kind: FilterKind, settings: FusionSettings, intrinsics: Intrinsics) -> DepthFilter:
    if kind == "median":
        return SpatialMedian(settings)
    if kind == "temporal":
        return TemporalRejection(settings, intrinsics)
    return PassThrough()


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


def _resolve_rule(
    spec: MethodSpec, method: str, settings: FusionSettings, rule: UpdateRule | str | None
) -> UpdateRule:
    if not spec.uses_reliability:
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
        camera_id: str = "front",
    ) -> None:
        spec = METHOD_TABLE.get(method)
        if spec is None:
            raise InputError(f"unknown fusion method {method!r}; choose one of {', '.join(METHODS)}")
        if backend not in ("numba", "numpy"):
            raise InputError(f"unknown backend {backend!r}; choose 'numba' or 'numpy'")
        self._rule = _resolve_rule(spec, method, settings, rule)
        self.settings = settings
        self.intrinsics = intrinsics
        self.method = method
        self.spec = spec
        self.backend: Backend = backend
        self.grid = RollingGrid(settings.grid.cells, settings.grid.resolution_m)
        self._p: F32 = self.grid.add_layer("p", np.float32, 0.5)  # type: ignore[assignment]
        self._state: npt.NDArray[np.int8] = self.grid.add_layer("state", np.int8, -1)  # type: ignore[assignment]
        self.filter = make_filter(spec.filter, settings, intrinsics)
        self.integrator: Integrator
        if spec.integrator == "tsdf":
            self.integrator = TsdfIntegrator(settings, intrinsics, self.grid)
        else:
            mode: RgfMode = settings.rgf.mode if spec.uses_reliability else "weighted_gate"
            self.integrator = RgfIntegrator(settings, intrinsics, self.grid, mode, self._rule, backend)
        self._costs: npt.NDArray[np.uint8] = np.full(self.grid.shape, 255, np.uint8)
        self._inflater = Inflater(settings.grid.resolution_m, settings.inflation)
        self._ones = UnitReliability(intrinsics.shape)
        self._degraded = DegradedMonitor(settings.degraded)
        self.last_accepted_depth_m: F32 = np.zeros(intrinsics.shape, np.float32)
        self.frame_index = 0
        self._started = False
        self.primary_camera = camera_id
        self._cameras: dict[str, _Camera] = {
            camera_id: _Camera(
                intrinsics,
                self.filter,
                self.integrator,
                self._ones,
                self.last_accepted_depth_m,
                *self._panes(intrinsics),
            )
        }
        self.last_pane_pixels = 0  # pixels the last frame's pane completion filled
        self._primary_xy: tuple[float, float] | None = None

    @property
    def cameras(self) -> tuple[str, ...]:
        """The rig's camera ids, the first camera first."""
        return tuple(self._cameras)

    def add_camera(self, camera_id: str, intrinsics: Intrinsics) -> None:
        """Add a camera of the rig; its frames go to ``update(..., camera_id=...)``.

        Only the RGF integrators share a grid this way (TSDF's voxel layers are per camera model);
        a TSDF method or a camera id already present raises ``InputError``.
        """
        if camera_id in self._cameras:
            raise InputError(f"camera {camera_id!r} is already part of the rig")
        if self.spec.integrator != "rgf":
            raise InputError(
                f"method {self.method} (integrator {self.spec.integrator}) fuses one camera only"
            )
        mode: RgfMode = self.settings.rgf.mode if self.spec.uses_reliability else "weighted_gate"
        self._cameras[camera_id] = _Camera(
            intrinsics,
            make_filter(self.spec.filter, self.settings, intrinsics),
            RgfIntegrator(self.settings, intrinsics, self.grid, mode, self._rule, self.backend),
            UnitReliability(intrinsics.shape),
            np.zeros(intrinsics.shape, np.float32),
            *self._panes(intrinsics),
        )

    def _panes(self, intrinsics: Intrinsics) -> tuple[PaneParams | None, PaneScratch | None]:
        if not (self.spec.uses_reliability and self.settings.panes.enabled):
            return None, None
        return pane_params(self.settings, intrinsics), PaneScratch(intrinsics.shape)

    def accepted_depth_m(self, camera_id: str | None = None) -> F32:
        """The depth ``camera_id``'s last frame had accepted (default: the first camera's,
        ``last_accepted_depth_m``); an id not in the rig raises ``InputError``."""
        cam = self._cameras.get(self.primary_camera if camera_id is None else camera_id)
        if cam is None:
            raise InputError(f"camera {camera_id!r} is not part of the rig ({', '.join(self._cameras)})")
        return cam.last_accepted_depth_m

    # -- public API -------------------------------------------------------------------------
    @property
    def rule(self) -> UpdateRule:
        """The per-cell update rule in use (``PAPER`` for the baselines)."""
        return self._rule

    def reset(self) -> None:
        """Forget the map, the filter's and integrator's state and the degraded-mode history."""
        self.grid.reset()
        self._costs[...] = 255
        for cam in self._cameras.values():
            cam.filter.reset()
            cam.integrator.reset()
            cam.last_accepted_depth_m[...] = 0.0
        self._degraded.reset()
        self.frame_index = 0
        self._started = False
        self._primary_xy = None

    def update(
        self,
        depth_m: F32,
        T_world_camera: F64,
        reliability: F32 | None = None,
        robot_xy_m: tuple[float, float] | None = None,
        ungated: bool = False,
        camera_id: str | None = None,
    ) -> CostmapSnapshot:
        """Fuse one frame and return the new snapshot; bad input raises ``InputError``, state untouched.

        ``depth_m`` float32 (H, W) metres, 0 = no measurement; ``T_world_camera`` float64 (4, 4) rigid;
        ``reliability`` float32 (H, W) in [0, 1], required for ``drm_rgf`` and ignored by baselines;
        ``robot_xy_m`` centre of the rolling window (default: the camera's x, y).

        ``ungated=True`` (drm_rgf only, ``reliability`` must be None): the frame has no reliability map.
        It is fused with R = 1 on every pixel (validity gating on the same map) and enters the
        degraded-mode ratio as fully unreliable (ratio 1.0): nothing in it was vouched for.

        ``camera_id`` (default: the first camera) names the rig's camera that took the frame; an id
        not added with ``add_camera`` raises ``InputError``.
        """
        cam_id = self.primary_camera if camera_id is None else camera_id
        cam = self._cameras.get(cam_id)
        if cam is None:
            raise InputError(f"camera {cam_id!r} is not part of the rig ({', '.join(self._cameras)})")
        k = cam.intrinsics
        rel: F32
        if ungated:
            if not self.spec.uses_reliability or reliability is not None:
                raise InputError("ungated=True applies to drm_rgf frames without a reliability map")
            depth = check_depth(depth_m, k)
            rel = cam.ones()
        elif self.spec.uses_reliability:
            if reliability is None:
                raise InputError("method drm_rgf needs a reliability map (float32 (H, W) in [0, 1])")
            depth, rel = check_depth_and_reliability(depth_m, reliability, k)
        else:
            depth = check_depth(depth_m, k)
            rel = cam.ones()
        pose = check_camera_pose(T_world_camera)
        centre = _check_robot_xy(robot_xy_m)
        own_xy = (float(pose[0, 3]), float(pose[1, 3]))
        if centre is None:
            # the window follows the first camera; another camera's frame leaves it where it is
            centre = own_xy if cam_id == self.primary_camera or self._primary_xy is None else self._primary_xy
        if cam_id == self.primary_camera:
            self._primary_xy = own_xy

        # From here on nothing can fail on the input: mutate state.
        self.grid.recenter(*centre)
        depth = cam.filter.apply(depth)
        fused_depth, fused_rel = depth, rel
        self.last_pane_pixels = 0
        if cam.panes is not None and not ungated:
            if self.backend == "numpy":
                fused_depth, fused_rel, self.last_pane_pixels = complete_panes_numpy(
                    depth, rel, pose, cam.panes
                )
            else:
                fused_depth, fused_rel, self.last_pane_pixels = complete_panes(
                    depth, rel, pose, cam.panes, cam.pane_scratch
                )
        counts = cam.integrator.integrate(fused_depth, fused_rel, pose, cam.last_accepted_depth_m)
        costs = self._inflate()
        if ungated:
            ratio = 1.0
        elif self.settings.degraded.trigger == "path":
            ratio = path_gated_ratio(depth, rel, pose, k, self.settings, check=False)
        else:
            if self.last_pane_pixels:
                # the degraded mode judges the frame as measured: completed panes stay unreliable there
                # (recounted only here: the path trigger reads the measured frame itself)
                sr = self.settings
                counts = frame_counts(
                    *valid_and_low(depth, rel, sr.sensor.range_min_m, sr.sensor.range_max_m, sr.rgf.tau_r)
                )
            ratio = self._degraded.ratio(
                counts.n_low_valid, counts.n_valid, counts.n_low_all, counts.n_pixels
            )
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
    def _inflate(self) -> npt.NDArray[np.uint8]:
        if self.backend == "numpy":
            self._costs[...] = inflate_numpy(self._state, self.grid.resolution_m, self.settings.inflation)
        else:
            self._inflater.inflate(self._state, self._costs)
        return self._costs
