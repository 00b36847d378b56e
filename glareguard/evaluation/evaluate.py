"""The ``glareguard eval --profile`` driver: plan -> run trials -> tables -> runtime -> report + plots.

Records of finished trials are appended to ``OUT/records.jsonl`` as they arrive, so an interrupted run
resumes where it stopped (same profile and code; a record of other model bytes is run again,
``runner.stale_records``). ``results.json`` holds every table; the
honesty checks are part of it and of the report, and a failed check makes the command exit non-zero.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from glareguard.errors import ConfigError, ModelError
from glareguard.evaluation.jobs import trial_rig
from glareguard.evaluation.plan import build_plan
from glareguard.evaluation.plots import fig3, fig4
from glareguard.evaluation.profiles import EvalProfile
from glareguard.evaluation.report import render
from glareguard.evaluation.runner import json_safe, run_logged
from glareguard.evaluation.runtime import measure_runtime
from glareguard.evaluation.tables import build_tables, goal_checks, honesty_checks
from glareguard.extras import require

PROTOCOL = (
    "Closed loop at 5 Hz: each step renders the D435 frame at the robot's pose (glareguard.sim), runs "
    "DRM-Net through ONNX Runtime (1 thread per worker) for DRM+RGF, updates the method's CostmapEngine, "
    "plans (8-connected A* on Nav2 costs, replanning at 1 Hz, when the path is blocked and after a stop) and "
    "moves a differential-drive robot (0.5 m/s, footprint radius 0.2 m = inscribed radius of the inflation).",
    "Camera rate: the D435 streams at 30 FPS and lambda = 0.85 is per camera frame, so each 0.2 s step's "
    "frame is fused 6 times (NavSettings.camera_frames_per_step; sample and hold: pose and artifacts are "
    "frozen within a step). DRM-Net runs once per rendered frame. The clean-depth region engine fuses once.",
    "Costmap window: Table II settings except that the window covers the whole scene and stays put "
    "(a global costmap), so FOR / FSR are scored on every cell the trajectory saw; the final map of the "
    "trial is scored. Evaluation region = cells a second engine fed with the clean depth observed.",
    "Trial i of a setting: scene category SCENES[i % 3], scene seed i // 3, that scene's first start-goal "
    "pair (3-9 m apart on the full profile); every method gets the same tasks, so Table IX pairs trials.",
    "Success = goal within 0.25 m, no contact, within 2.5 x the ideal time + 15 s. Collision = the footprint "
    "touched the true geometry (glass included). Emergency stop = a lethal cell in the footprint-wide box "
    "up to 0.3 m ahead while driving forward; each transition into it counts once.",
    "When no path exists the navigation costmap is cleared (Nav2's ClearEntireCostmap recovery, at most "
    "every 5 s) and the robot spins; a robot that follows a path without moving 0.5 m in 10 s (Nav2's "
    "SimpleProgressChecker, e.g. held by an emergency stop) gets the costmap cleared and the next recovery "
    "of Nav2's round robin (spin 90 deg, wait 5 s, back up 0.3 m). Costmap metrics score a second, "
    "never-cleared copy of the method's map.",
    "PLR denominator = the distance the same robot drives on the true-geometry costmap (an ideal sensor).",
    "RGF gate tau_R = 0.3 (the paper's fixed value) in every table; the model's own validation-chosen "
    "tau_R is reported and gets its own Table VII row.",
    "The slow-down policy (Discussion C) is off in Tables III-IX, as in the paper; the degraded-mode table "
    "runs DRM+RGF with and without it.",
    "Table VI's oracle rows feed the fusion rules the soft target of Eq. 1 computed from the clean depth "
    "(a perfect estimator of the training target): they separate the fusion rule's limits from the estimator's.",
)


def resolve_model(model: Path | None) -> Path:
    """The ONNX model to evaluate: the given path, or the shipped ``glareguard/models/drm_net.onnx``."""
    from glareguard.services.reliability.model_file import DEFAULT_MODEL_PATH

    path = model if model is not None else DEFAULT_MODEL_PATH
    if not path.exists():
        raise ModelError(
            f"model file {path} does not exist (pass --model PATH until the trained model ships)"
        )
    return path


def _shown_path(path: Path) -> str:
    """``path`` relative to the working directory when it lies below it, so a report made in a checkout
    does not name the machine's folders."""
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def run_evaluation(
    profile: EvalProfile,
    out_dir: Path,
    model: Path | None,
    command: str,
    deadline_unix_s: float | None = None,
    ablation_dir: Path | None = None,
) -> dict[str, Any]:
    """Run ``profile`` and write report.md, results.json and the figures into ``out_dir``.

    ``deadline_unix_s``: start no trial after it (see ``runner.run_specs``); the report says so.
    ``ablation_dir``: where Table IV's ablation models are (default: the model's folder).
    """
    from glareguard.services.reliability.estimator import ReliabilityEstimator

    require("plots", what="glareguard eval --profile (report.md's figures)")  # before hours of trials
    t0 = time.perf_counter()
    model_path = resolve_model(model)
    est = ReliabilityEstimator(model_path, threads=1)
    est.setup()
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cannot create output folder {out_dir}: {exc}") from exc
    plan = build_plan(
        profile,
        str(model_path),
        ablation_dir if ablation_dir is not None else model_path.parent,
        est.tau_r,
    )
    specs = plan.all_specs()
    log = out_dir / "records.jsonl"
    trigger_keys = frozenset(s.key for g in plan.trigger_check_specs().values() for s in g)
    ran: list[str] = []  # keys of the trials this call ran (the log is gigabytes: not re-read to count)
    records = run_logged(
        specs,
        profile.workers,
        log,
        f"eval {profile.name}",
        deadline_unix_s,
        (),
        trigger_keys,
        lambda rec: ran.append(rec["key"]),
    )
    tables = build_tables(plan, records, est.tau_r)
    runtime = measure_runtime(str(model_path), profile.runtime_frames)
    results: dict[str, Any] = {
        "profile": profile.name,
        "model": {"path": _shown_path(model_path), "model_id": est.model_id, "tau_r": est.tau_r},
        "config": {
            **profile.model_dump(),
            "trials_planned": len(specs),
            "trials_run": sum(s.key in records and "error" not in records[s.key] for s in specs),
            "trials_run_this_call": len(ran),  # the rest were reused from records.jsonl
            "deadline_unix_s": deadline_unix_s,
            "rig": [c.id for c in trial_rig(profile.cameras)],
        },
        "failed_trials": [{"key": k, "error": v["error"]} for k, v in records.items() if "error" in v],
        **tables,
        "table_x": runtime,
        "honesty": honesty_checks(tables["table_v"]),
        "goals": goal_checks(tables["table_v"]),
        "goals_rate_rule": goal_checks(tables["table_v"], "drm_rgf:rate"),
        "protocol": list(PROTOCOL),
        "wall_s": time.perf_counter() - t0,
    }
    figures: dict[str, str] = {}
    fig3(tables["table_v"], out_dir / "fig3_glare_levels.png")
    figures["fig3"] = "fig3_glare_levels.png"
    b = records.get(plan.table_v[("L2", "baseline_tsdf")][0].key)
    d = records.get(plan.table_v[("L2", "drm_rgf")][0].key)
    if b is not None and d is not None and "map_state" in b and "map_state" in d:
        fig4(b, d, out_dir / "fig4_trajectories.png")
        figures["fig4"] = "fig4_trajectories.png"
    results = json_safe(results)
    (out_dir / "results.json").write_text(json.dumps(results, indent=1), encoding="utf-8")
    (out_dir / "report.md").write_text(render(results, command, figures), encoding="utf-8")
    return results
