"""The camera-rig comparison (``glareguard eval --compare-cameras 1,3``): the same L2 tasks driven with one
front camera and with the first N cameras of the standard rig, every camera fused into one costmap.

Trial i of a setting is Table V's trial i (scene ``SCENES[i % 3]``, seed ``i // 3``), so each method's
one-camera and rig trials are paired task for task. Specs are ordered trial by trial across settings, so
a deadline leaves every setting with about the same N. ``OUT/multicam.json`` holds, per (method, rig),
the Table V columns (``tables.summarize``), the mean wall time per trial and the evaluation region's
size (cells the clean depth of the rig observed: what the extra cameras add); and one row per trial.
Records are logged to ``OUT/multicam_records.jsonl`` (without the reliability pixel samples), so an
interrupted run resumes.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from glareguard.errors import ConfigError
from glareguard.evaluation.jobs import TrialSpec, trial_rig
from glareguard.evaluation.plan import trial_scene
from glareguard.evaluation.profiles import EvalProfile
from glareguard.evaluation.runner import json_safe, run_logged
from glareguard.evaluation.tables import _nanmean, summarize
from glareguard.services.fusion.engine import METHOD_TABLE
from glareguard.services.fusion.rules import VARIANTS

# DRM+RGF as deploy/fusion.yaml ships it (the `rate` update rule) and the strongest filter baseline.
STUDY_METHODS: tuple[str, ...] = ("drm_rgf:rate", "spatial_median")
STUDY_GLARE = "L2"
TRIAL_FIELDS: tuple[str, ...] = (
    "scene",
    "scene_seed",
    "outcome",
    "FOR",
    "FSR",
    "obstacle_recall",
    "stops",
    "distance_m",
    "time_s",
    "n_free_cells",
    "n_obstacle_cells",
    "wall_s",
)


def parse_camera_counts(text: str) -> tuple[int, ...]:
    """``"1,3"`` -> (1, 3); ConfigError for anything but distinct counts of the standard rig."""
    try:
        counts = tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError as exc:
        raise ConfigError(f"--compare-cameras takes counts like 1,3, got {text!r}") from exc
    if not counts or len(set(counts)) != len(counts):
        raise ConfigError(f"--compare-cameras takes distinct counts like 1,3, got {text!r}")
    for n in counts:
        trial_rig(n)
    return counts


def study_specs(
    profile: EvalProfile,
    model: str | None,
    methods: Sequence[str],
    camera_counts: Sequence[int],
    trials: int,
) -> dict[tuple[str, int], list[TrialSpec]]:
    """Specs per (method, cameras): Table V's trials 0..trials-1 at L2 with the profile's sensor."""
    for m in methods:
        base, _, variant = m.partition(":")
        spec = METHOD_TABLE.get(base)
        if spec is None or (variant and (base != "drm_rgf" or variant not in VARIANTS)):
            raise ConfigError(
                f"unknown method {m!r}; choose among {', '.join(METHOD_TABLE)} or drm_rgf:<variant> "
                f"({', '.join(VARIANTS)})"
            )
        if spec.integrator != "rgf" and any(n > 1 for n in camera_counts):
            raise ConfigError(f"method {m} fuses one camera only (its TSDF volume is per camera)")
    out: dict[tuple[str, int], list[TrialSpec]] = {}
    for m in methods:
        for n in camera_counts:
            out[(m, n)] = []
            for i in range(trials):
                scene, seed = trial_scene(i)
                out[(m, n)].append(
                    TrialSpec(
                        glare=STUDY_GLARE,
                        method=m,
                        scene=scene,
                        scene_seed=seed,
                        model=model,
                        width=profile.width,
                        height=profile.height,
                        min_distance_m=profile.min_distance_m,
                        max_distance_m=profile.max_distance_m,
                        cameras=n,
                    )
                )
    return out


def summarize_study(
    groups: dict[tuple[str, int], list[TrialSpec]], records: dict[str, dict[str, Any]]
) -> list[dict[str, Any]]:
    """One row per (method, cameras): the rig, N, Table V's columns, wall time, region size."""
    rows: list[dict[str, Any]] = []
    for (m, n), specs in groups.items():
        recs = [records[s.key] for s in specs if s.key in records and "error" not in records[s.key]]
        rows.append(
            {
                "method": m,
                "cameras": n,
                "rig": [c.id for c in trial_rig(n)],
                **summarize(recs),
                "failed": sum(s.key in records and "error" in records[s.key] for s in specs),
                "wall_s_per_trial": _nanmean([r["wall_s"] for r in recs]),
                "region_free_cells": _nanmean([float(r["n_free_cells"]) for r in recs]),
                "region_obstacle_cells": _nanmean([float(r["n_obstacle_cells"]) for r in recs]),
            }
        )
    return rows


def run_camera_study(
    profile: EvalProfile,
    out_dir: Path,
    model: Path | None,
    command: str,
    camera_counts: Sequence[int] = (1, 3),
    methods: Sequence[str] = STUDY_METHODS,
    trials: int | None = None,
    deadline_unix_s: float | None = None,
) -> dict[str, Any]:
    """Run the comparison and write ``out_dir/multicam.json``; returns its content (see the module)."""
    from glareguard.evaluation.evaluate import resolve_model

    t0 = time.perf_counter()
    n_trials = profile.trials_v if trials is None else trials
    if n_trials < 1:
        raise ConfigError(f"--trials must be >= 1, got {n_trials}")
    groups = study_specs(profile, None, methods, camera_counts, n_trials)  # checks the methods
    uses_model = any(METHOD_TABLE[m.partition(":")[0]].uses_reliability for m in methods)
    model_path = str(resolve_model(model)) if uses_model else None
    groups = study_specs(profile, model_path, methods, camera_counts, n_trials)
    order = [groups[g][i] for i in range(n_trials) for g in groups]
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cannot create output folder {out_dir}: {exc}") from exc
    log = out_dir / "multicam_records.jsonl"
    # the reliability pixel samples stay out of the log: the study reports no reliability metrics
    records = run_logged(
        order, profile.workers, log, "eval cameras", deadline_unix_s, drop_keys=("r_scores", "r_labels")
    )
    results: dict[str, Any] = {
        "command": command,
        "glare": STUDY_GLARE,
        "model": model_path,
        "profile": profile.model_dump(),
        "rigs": {str(n): [c.id for c in trial_rig(n)] for n in camera_counts},
        "trials_planned_per_setting": n_trials,
        "deadline_unix_s": deadline_unix_s,
        "host": {"cpus": os.cpu_count(), "niceness": os.nice(0)},
        "settings": summarize_study(groups, records),
        "trials": [
            {
                "method": m,
                "cameras": n,
                "key": s.key,
                **{k: records[s.key].get(k) for k in TRIAL_FIELDS},
            }
            if s.key in records and "error" not in records[s.key]
            else {"method": m, "cameras": n, "key": s.key, "error": records.get(s.key, {}).get("error")}
            for (m, n), specs in groups.items()
            for s in specs
            if s.key in records
        ],
        "wall_s": time.perf_counter() - t0,
    }
    results = json_safe(results)
    (out_dir / "multicam.json").write_text(json.dumps(results, indent=1), encoding="utf-8")
    return results
