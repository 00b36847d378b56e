"""The sensor and the method under test in the loop: simulator -> (DRM-Net) -> fusion engine -> costmap.

``SimPerception.observe(pose)`` renders the D435 frame at the robot's pose, runs the reliability
estimator when the method needs it, updates the method's engine, and feeds the clean reference depth to
a second engine whose observed cells form the evaluation region. It also keeps the per-frame
accepted-evidence statistics of Table III and a pixel sample of (1 - R, corrupted) for AUPRC / F1.

With the Nav2 clear-costmap recovery the navigation engine can be reset mid-trial, so a second,
never-cleared copy of the method's engine (``map_engine``) is what the costmap metrics score.

The engines' window covers the whole scene and stays centred on it (``robot_xy_m`` = scene centre):
navigation then plans on a global map and FOR / FSR are scored on every cell the trajectory saw.

Camera rate: the loop steps every ``dt_s`` (0.2 s) but the D435 streams at 30 FPS and the paper's
forgetting factor lambda = 0.85 is per camera frame. ``frames_per_step`` (6) holds each rendered frame
for the camera frames of its step: the method fuses it that many times, so a cell's evidence builds up
and decays at the robot's rate in seconds. Fusing once per step would stretch lambda's time constant
from 0.22 s to 1.3 s and let every EMA method average phantoms away (seen once on a few L2 trials
before the spike-offset bound: both validity gating and the baseline TSDF had a much lower FOR with one
fusion per step than with six; no committed artifact, see docs/simulator.md). Holding is an
approximation: within a step the pose and the artifacts do not change, which over-counts artifacts
shorter than a step. The reliability estimator runs once per rendered frame (its input is the same).

A rig (``rig``, e.g. the first N cameras of ``STANDARD_RIG``): each step renders every camera at its
mount pose on the robot (``glareguard.sim.rig``, the source service's helpers; camera i has its own
simulator seeded ``seed + i``), runs the estimator on each camera's frame (with that camera's previous
depth) and fuses all of them, camera after camera, into the same engines (``CostmapEngine.add_camera``):
the planner sees one costmap holding every camera, and the clean-depth region holds every camera's view.
The first camera is the engines' own (the window follows it). The default rig is one front camera at
the base, which runs exactly the single-camera loop. Per-step times (``t_fusion_s``) are of fusing
every camera's frame once; ``t_drm_s`` has one entry per camera frame.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from glareguard import metrics
from glareguard.camera import Intrinsics
from glareguard.errors import InputError
from glareguard.navsim.grid import GridFrame
from glareguard.navsim.robot import Pose2D
from glareguard.navsim.trial import CostmapView
from glareguard.reference.targets import soft_target
from glareguard.services.fusion.engine import CostmapEngine, CostmapSnapshot
from glareguard.services.fusion.settings import FusionSettings, GridSettings
from glareguard.services.source.settings import RigCamera
from glareguard.sim import Scene
from glareguard.sim.corruption.profile import GlareProfile
from glareguard.sim.rig import mount_base_pose, rig_simulators
from glareguard.sim.simulator import SimFrame

F32 = npt.NDArray[np.float32]


class ReliabilitySource:
    """Anything with ``predict(rgb, depth_m, prev_depth_m) -> float32 (H, W)`` (the DRM estimator)."""

    def predict(
        self, rgb: npt.NDArray[np.uint8] | None, depth_m: F32, prev_depth_m: F32 | None = None
    ) -> F32:
        raise NotImplementedError


def window_size_m(
    scene: Scene, resolution_m: float, margin_m: float = 1.0
) -> tuple[float, tuple[float, float]]:
    """(side of a square window covering the scene plus ``margin_m``, its centre) for ``GridSettings.size_m``."""
    xmin, ymin, xmax, ymax = scene.outer_bounds_xy_m()
    side = max(xmax - xmin, ymax - ymin) + 2.0 * margin_m
    side = math.ceil(side / resolution_m) * resolution_m
    return side, ((xmin + xmax) / 2.0, (ymin + ymax) / 2.0)


def scene_fusion_settings(base: FusionSettings, scene: Scene) -> tuple[FusionSettings, tuple[float, float]]:
    """``base`` with its window enlarged to cover ``scene``; returns the settings and the window centre."""
    side, centre = window_size_m(scene, base.grid.resolution_m)
    grid = GridSettings(size_m=max(side, base.grid.size_m), resolution_m=base.grid.resolution_m)
    return base.model_copy(update={"grid": grid}), centre


@dataclass
class EvidenceStats:
    """Table III counts of one evidence stream, pooled over frames (``glareguard.metrics.DepthStats``)."""

    stats: metrics.DepthStats = metrics.EMPTY_DEPTH_STATS

    def add(self, accepted_m: F32, reference_m: F32) -> None:
        self.stats = self.stats + metrics.depth_corruption_stats(accepted_m, reference_m)

    def summary(self) -> dict[str, float]:
        """hole_rate and spike_rate in %, rmse_m."""
        st = self.stats
        return {"hole_rate": 100.0 * st.hole_rate, "spike_rate": 100.0 * st.spike_rate, "rmse_m": st.rmse_m}


class SimPerception:
    """Closed-loop perception of one trial (see the module docstring)."""

    def __init__(
        self,
        scene: Scene,
        glare: str,
        engine: CostmapEngine,
        oracle: CostmapEngine,
        centre_xy_m: tuple[float, float],
        intrinsics: Intrinsics,
        estimator: ReliabilitySource | None,
        seed: int,
        profile: GlareProfile | None = None,
        sample_every: int = 64,
        oracle_reliability: bool = False,
        map_engine: CostmapEngine | None = None,
        frames_per_step: int = 1,
        rig: Sequence[RigCamera] | None = None,
    ) -> None:
        if frames_per_step < 1:
            raise InputError(f"frames_per_step must be >= 1, got {frames_per_step}")
        self.rig: tuple[RigCamera, ...] = tuple(rig) if rig else (RigCamera(id=engine.primary_camera),)
        ids = [c.id for c in self.rig]
        if len(set(ids)) != len(ids):
            raise InputError(f"rig camera ids must be unique, got {ids}")
        # The rig's first camera is each engine's own; the others are added (a TSDF method refuses).
        for e in (engine, oracle, map_engine):
            if e is not None:
                for cam in self.rig[1:]:
                    e.add_camera(cam.id, intrinsics)
        self.sims = rig_simulators(scene, glare, len(self.rig), intrinsics, seed=seed, profile=profile)
        self.sim = self.sims[0]
        self.engine = engine
        self.map_engine = map_engine
        self.frames_per_step = frames_per_step
        self.clears = 0
        self.oracle = oracle
        self.centre = centre_xy_m
        self.estimator = estimator
        self.oracle_reliability = oracle_reliability
        self.raw = EvidenceStats()
        self.accepted = EvidenceStats()
        self.low_ratio: list[float] = []
        self._prev_depth: list[F32 | None] = [None] * len(self.rig)
        self._sample_every = sample_every
        self._rng = np.random.default_rng(seed)
        self.scores: list[npt.NDArray[np.float32]] = []
        self.labels: list[npt.NDArray[np.bool_]] = []
        self.t_drm_s: list[float] = []
        self.t_fusion_s: list[float] = []
        self.last: CostmapSnapshot | None = None
        self.last_oracle: CostmapSnapshot | None = None
        self.last_map: CostmapSnapshot | None = None

    def observe(self, pose: Pose2D) -> CostmapView:
        """Render every rig camera at ``pose``, update the engines, return the method's costmap."""
        views: list[tuple[str | None, npt.NDArray[np.float64], SimFrame, F32 | None]] = []
        for i, (cam, sim) in enumerate(zip(self.rig, self.sims, strict=True)):
            T = sim.camera_pose(*mount_base_pose(cam, pose.x_m, pose.y_m, pose.yaw_rad))
            f = sim.render(T)
            rel: F32 | None = None
            if self.oracle_reliability:
                # Upper bound: the soft target of Eq. 1 computed from the clean depth (a perfect estimator).
                rel = soft_target(f.depth_m, f.depth_gt_m)
            elif self.estimator is not None:
                t0 = time.perf_counter()
                rel = self.estimator.predict(f.rgb, f.depth_m, self._prev_depth[i])
                self.t_drm_s.append(time.perf_counter() - t0)
                self._sample(rel, f.depth_m, f.depth_gt_m)
            self._prev_depth[i] = f.depth_m
            # None: the engine's own (first) camera
            views.append((None if i == 0 else cam.id, T, f, rel))
        k = self.frames_per_step
        t0 = time.perf_counter()
        ratios: list[float] = []
        for _ in range(k):
            ratios = []
            for cid, T, f, rel in views:
                snap = self.engine.update(f.depth_m, T, rel, robot_xy_m=self.centre, camera_id=cid)
                ratios.append(snap.low_reliability_ratio)
        self.t_fusion_s.append((time.perf_counter() - t0) / k)
        # The region only needs each cell observed once: the clean reference is fused once per step.
        for cid, T, f, _ in views:
            self.last_oracle = self.oracle.update(
                f.depth_gt_m, T, None, robot_xy_m=self.centre, camera_id=cid
            )
        self.last = snap
        # The mapping copy is never cleared by navigation recoveries: it is what FOR / FSR score.
        if self.map_engine is None:
            self.last_map = snap
        else:
            for _ in range(k):
                for cid, T, f, rel in views:
                    self.last_map = self.map_engine.update(
                        f.depth_m, T, rel, robot_xy_m=self.centre, camera_id=cid
                    )
        s = self.engine.settings.sensor
        for cid, _, f, _ in views:
            raw = np.where(
                (f.depth_m >= s.range_min_m) & (f.depth_m <= s.range_max_m), f.depth_m, np.float32(0.0)
            )
            self.raw.add(raw.astype(np.float32), f.depth_gt_m)
            self.accepted.add(self.engine.accepted_depth_m(cid), f.depth_gt_m)
        # the low-reliability ratio of the step's last fusion round, averaged over the cameras
        self.low_ratio.append(ratios[0] if len(ratios) == 1 else float(np.mean(ratios)))
        frame = GridFrame(
            snap.origin_xy_m, snap.resolution_m, (int(snap.costs.shape[0]), int(snap.costs.shape[1]))
        )
        return CostmapView(snap.costs, frame, snap.degraded)

    def clear_costmap(self) -> None:
        """Nav2 ClearEntireCostmap on the navigation engine (the mapping copy keeps its map)."""
        if self.map_engine is None:
            # Keep the map that is scored: split it off before the first clear.
            raise RuntimeError("clear_costmap needs a map_engine (the never-cleared copy) to score")
        self.engine.reset()
        self.clears += 1

    def _sample(self, rel: F32, depth_m: F32, depth_gt_m: F32) -> None:
        # A sparse random pixel sample keeps AUPRC inputs small; label = corrupted per Table III's rules.
        corrupted, evaluable = metrics.corrupted_mask(depth_m, depth_gt_m)
        idx = np.flatnonzero(evaluable.ravel())
        if idx.size == 0:
            return
        k = max(1, idx.size // self._sample_every)
        pick = self._rng.choice(idx, size=k, replace=False)
        self.scores.append((1.0 - rel.ravel()[pick]).astype(np.float32))
        self.labels.append(corrupted.ravel()[pick])
