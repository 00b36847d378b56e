"""One closed-loop trial as a picklable job: spec in, plain-dict record out (runs in a worker process).

A spec names the glare level, the method (one of the engine's ``METHODS`` or ``drm_rgf:<variant>``),
fusion overrides (``rgf.lambda_=0.75``), the scene (category or a degraded-mode variant), the scene
seed, whether the slow-down policy is on and how many cameras of the standard rig the robot carries
(``cameras``: 1 = the front camera, the paper's setup; 3 = front, left, right; see
``glareguard.evaluation.perception``; the TSDF baseline fuses one camera only). Trial i of a setting
uses scene ``SCENES[i % 3]`` with seed ``i // 3`` and that scene's first start-goal pair, so every
method sees the same tasks (paired trials) and a Table VIII trial (scene c, j) is the same job as
Table V's trial 3 j + index(c).
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from glareguard.camera import D435_848x480, Intrinsics
from glareguard.errors import ConfigError
from glareguard.evaluation.perception import SimPerception, scene_fusion_settings
from glareguard.evaluation.region import align
from glareguard.evaluation.scenes import build_scene
from glareguard.navsim.goals import inflation_for, make_start_goals, reference_costmap
from glareguard.navsim.robot import Pose2D
from glareguard.navsim.settings import NavSettings, SlowdownSettings
from glareguard.navsim.trial import CostmapView, Perception, run_trial
from glareguard.services.fusion.engine import METHODS, CostmapEngine
from glareguard.services.fusion.rules import VARIANTS
from glareguard.services.fusion.settings import FusionSettings
from glareguard.services.source.settings import STANDARD_RIG, RigCamera
from glareguard.settings import apply_overrides
from glareguard.sim.corruption.profile import glare_profile

RELIABILITY_METHODS = ("drm_rgf",)
ORACLE_MODEL = "oracle"
# In every trial key: records cached by an older loop are run again, not mixed in (2: the method
# fuses at the camera rate, ``NavSettings.camera_frames_per_step``).
LOOP_VERSION = 2


@dataclass(frozen=True)
class TrialSpec:
    """Everything that determines one trial; equal specs give identical results (cache key)."""

    glare: str
    method: str
    scene: str
    scene_seed: int
    fusion_overrides: tuple[str, ...] = ()
    slowdown: bool = False  # the paper's tables run without the Discussion C policy
    model: str | None = None  # ONNX path; None = the shipped model; "oracle" = Eq. 1 from the clean depth
    width: int = 848
    height: int = 480
    min_distance_m: float = 4.0
    max_distance_m: float = 9.0
    keep_maps: bool = False
    # Open loop: the method only maps, along the path the ideal-sensor robot drove (no navigation
    # coupling), so every method's map is scored at the same coverage.
    open_loop: bool = False
    # The first N cameras of ``STANDARD_RIG`` (front, left, right, rear), all fused into one costmap.
    cameras: int = 1
    # The simulator's artifact clock (``GlareProfile.artifact_clock``): "frames" or "view".
    artifact_clock: str = "frames"

    @property
    def key(self) -> str:
        """Stable identifier (used to deduplicate jobs shared by several tables)."""
        ov = ",".join(self.fusion_overrides)
        return (
            f"{self.glare}|{self.method}|{ov}|{self.scene}|{self.scene_seed}|sd={int(self.slowdown)}|"
            f"{self.model}|{self.width}x{self.height}|{self.min_distance_m}-{self.max_distance_m}"
            + f"|loop{LOOP_VERSION}"
            + ("|open-loop" if self.open_loop else "")
            + (f"|cams{self.cameras}" if self.cameras != 1 else "")
            + (f"|clock-{self.artifact_clock}" if self.artifact_clock != "frames" else "")
        )


def model_file(spec: TrialSpec) -> Path | None:
    """The ONNX file whose R the spec's trial runs on; None when it runs on none (a method without
    reliability maps, or the oracle)."""
    if spec.method.partition(":")[0] not in RELIABILITY_METHODS or spec.model == ORACLE_MODEL:
        return None
    from glareguard.services.reliability.model_file import DEFAULT_MODEL_PATH

    return Path(spec.model) if spec.model else DEFAULT_MODEL_PATH


@dataclass
class _Cache:
    estimators: dict[str, Any] = field(default_factory=dict)


_CACHE = _Cache()


def _estimator(model: str | None) -> Any:
    from glareguard.services.reliability.estimator import ReliabilityEstimator

    key = model or ""
    if key not in _CACHE.estimators:
        est = ReliabilityEstimator(Path(model) if model else None, threads=1)
        est.setup()
        _CACHE.estimators[key] = est
    return _CACHE.estimators[key]


def fusion_settings_for(spec: TrialSpec, nav: NavSettings) -> FusionSettings:
    """Table II settings with the footprint as inscribed radius, plus the spec's ``a.b=value`` overrides."""
    base = FusionSettings().model_copy(update={"inflation": inflation_for(nav)})
    data = apply_overrides(base.model_dump(), spec.fusion_overrides)
    try:
        return FusionSettings.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(f"invalid fusion overrides {spec.fusion_overrides}: {exc}") from exc


def trial_nav_settings(spec: TrialSpec) -> NavSettings:
    """The navigation settings of the spec's trial: the library's, with its slow-down policy on or off."""
    return NavSettings(slowdown=SlowdownSettings(enabled=spec.slowdown))


def settings_sha256(spec: TrialSpec) -> str:
    """SHA-256 of the fusion and navigation settings the spec's trial resolves to now.

    The trial key holds the overrides, not the library defaults they apply to, so a changed default
    would otherwise leave earlier records standing for a trial that now runs differently. With the
    slow-down policy off the degraded-mode thresholds and the slow-down policy do not steer the robot,
    so they are left out: a re-calibrated trigger re-runs the trials it drives, not every trial.
    """
    nav = trial_nav_settings(spec)
    fusion = fusion_settings_for(spec, nav).model_dump(mode="json")
    nav_data = nav.model_dump(mode="json")
    if not spec.slowdown:
        del fusion["degraded"]
        del nav_data["slowdown"]
    text = json.dumps({"fusion": fusion, "nav": nav_data}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def trigger_settings(spec: TrialSpec) -> dict[str, Any]:
    """The degraded-mode settings the spec's trial resolves to now (what ``trigger_time_s`` measures)."""
    return fusion_settings_for(spec, trial_nav_settings(spec)).degraded.model_dump(mode="json")


def measured_current_trigger(spec: TrialSpec, rec: dict[str, Any]) -> bool:
    """Whether the record's ``trigger_time_s`` was measured with the trigger the spec resolves to now."""
    return bool(rec.get("trigger_settings") == trigger_settings(spec))


def make_engine(spec: TrialSpec, settings: FusionSettings, intr: Intrinsics) -> CostmapEngine:
    """The engine of the spec's method; ``drm_rgf:<variant>`` is drm_rgf with that update rule."""
    base, _, variant = spec.method.partition(":")
    if variant:
        if base != "drm_rgf" or variant not in VARIANTS:
            raise ConfigError(f"unknown method {spec.method!r}")
        return CostmapEngine(settings, intr, "drm_rgf", rule=variant)
    if base not in METHODS:
        raise ConfigError(f"unknown method {spec.method!r}; choose one of {', '.join(METHODS)}")
    return CostmapEngine(settings, intr, base)


class _Oracle:
    """Perfect map (true geometry, fully known): the path a robot with an ideal sensor would drive."""

    def __init__(self, view: CostmapView) -> None:
        self.view = view

    def observe(self, pose: object) -> CostmapView:
        return self.view

    def clear_costmap(self) -> None:
        return None


def trial_rig(cameras: int) -> tuple[RigCamera, ...]:
    """The first ``cameras`` cameras of the standard rig; ConfigError outside 1..len(STANDARD_RIG)."""
    if not 1 <= cameras <= len(STANDARD_RIG):
        raise ConfigError(
            f"cameras must lie in 1..{len(STANDARD_RIG)} (the standard rig: "
            f"{', '.join(c.id for c in STANDARD_RIG)}), got {cameras}"
        )
    return STANDARD_RIG[:cameras]


def run_spec(spec: TrialSpec) -> dict[str, Any]:
    """Run one trial; returns a JSON-friendly record (see ``glareguard.evaluation.tables``)."""
    t_start = time.perf_counter()
    rig = trial_rig(spec.cameras)
    nav = trial_nav_settings(spec)
    scene, profile = build_scene(spec.scene, spec.scene_seed, spec.glare)
    if spec.artifact_clock != "frames":
        base = profile if profile is not None else glare_profile(scene.category, spec.glare)
        profile = replace(base, artifact_clock=spec.artifact_clock)  # type: ignore[arg-type]
    intr = (
        D435_848x480
        if (spec.width, spec.height) == (848, 480)
        else D435_848x480.scaled(spec.width, spec.height)
    )
    sg = make_start_goals(scene, 1, spec.scene_seed, nav, spec.min_distance_m, spec.max_distance_m)[0]
    ref_costs, ref_frame = reference_costmap(scene, nav)
    ideal = run_trial(
        scene.collides,
        sg.start,
        sg.goal_xy_m,
        _Oracle(CostmapView(ref_costs, ref_frame)),
        nav,
        sg.optimal_length_m,
    )
    optimal = ideal.distance_m if ideal.success else sg.optimal_length_m

    fs = fusion_settings_for(spec, nav)
    fs, centre = scene_fusion_settings(fs, scene)
    engine = make_engine(spec, fs, intr)
    # The scored copy that navigation recoveries never clear; an open-loop replay never clears at all.
    recovery = nav.recovery
    clears = recovery.clear_on_plan_failure or recovery.progress_timeout_s > 0.0
    map_engine = make_engine(spec, fs, intr) if clears and not spec.open_loop else None
    oracle = CostmapEngine(fs, intr, "validity_gating")
    uses_r = spec.method.partition(":")[0] in RELIABILITY_METHODS
    oracle_r = uses_r and spec.model == ORACLE_MODEL
    est = _estimator(spec.model) if uses_r and not oracle_r else None
    sim_seed = 1000 * spec.scene_seed + sum(map(ord, spec.scene))
    perception = SimPerception(
        scene,
        spec.glare,
        engine,
        oracle,
        centre,
        intr,
        est,
        sim_seed,
        profile=profile,
        oracle_reliability=oracle_r,
        map_engine=map_engine,
        frames_per_step=nav.camera_frames_per_step,
        rig=rig,
    )
    p: Perception = perception
    if spec.open_loop:
        for x_m, y_m, yaw_rad in ideal.trajectory:
            perception.observe(Pose2D(float(x_m), float(y_m), float(yaw_rad)))
        res = ideal
    else:
        res = run_trial(scene.collides, sg.start, sg.goal_xy_m, p, nav, sg.optimal_length_m)

    snap, osnap = perception.last_map, perception.last_oracle
    assert snap is not None and osnap is not None
    ref_occ, ref_origin = scene.reference_occupancy(
        resolution_m=fs.grid.resolution_m, z_band_m=(fs.band.z_min_m, fs.band.z_max_m)
    )
    maps = align(
        snap.state,
        snap.origin_xy_m,
        osnap.state,
        osnap.origin_xy_m,
        ref_occ,
        ref_origin,
        fs.grid.resolution_m,
    )
    from glareguard.evaluation.scores import costmap_scores

    scores = costmap_scores(maps.state, maps.reference, maps.region, maps.surface)
    rec: dict[str, Any] = {
        "key": spec.key,
        "glare": spec.glare,
        "method": spec.method,
        "overrides": list(spec.fusion_overrides),
        "scene": spec.scene,
        "scene_seed": spec.scene_seed,
        "slowdown": spec.slowdown,
        "open_loop": spec.open_loop,
        "outcome": res.outcome,
        "time_s": res.time_s,
        "distance_m": res.distance_m,
        "optimal_m": optimal,
        "grid_path_m": sg.optimal_length_m,
        "stops": res.stops,
        "replans": res.replans,
        "plan_failures": res.plan_failures,
        "clears": res.clears,
        "recoveries": res.recoveries,
        "degraded_time_s": res.degraded_time_s,
        "trigger_time_s": res.trigger_time_s,
        "trigger_settings": fs.degraded.model_dump(mode="json"),  # what trigger_time_s was measured with
        "pause_time_s": res.pause_time_s,
        "frames": len(perception.t_fusion_s),
        "camera_frames_per_step": perception.frames_per_step,
        "cameras": [c.id for c in perception.rig],
        **scores,
        "raw_evidence": perception.raw.summary(),
        "accepted_evidence": perception.accepted.summary(),
        "low_ratio_mean": float(np.mean(perception.low_ratio)) if perception.low_ratio else math.nan,
        "t_drm_ms": 1000.0 * float(np.median(perception.t_drm_s)) if perception.t_drm_s else math.nan,
        "t_fusion_ms": 1000.0 * float(np.median(perception.t_fusion_s))
        if perception.t_fusion_s
        else math.nan,
        "wall_s": time.perf_counter() - t_start,
    }
    if perception.scores:
        rec["r_scores"] = np.concatenate(perception.scores).tolist()
        rec["r_labels"] = np.concatenate(perception.labels).astype(int).tolist()
    if spec.keep_maps:
        rec["trajectory"] = res.trajectory[:, :2].tolist()
        rec["ideal_trajectory"] = ideal.trajectory[:, :2].tolist()
        rec["goal"] = list(sg.goal_xy_m)
        rec["map_state"] = maps.state.tolist()
        rec["map_reference"] = maps.reference.astype(int).tolist()
        rec["map_origin"] = list(ref_origin)
        rec["resolution_m"] = fs.grid.resolution_m
    return rec
