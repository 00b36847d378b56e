"""Closed-loop study of the degraded-mode trigger (docs/degraded-mode.md).

Runs DRM+RGF with the shipped model at L2 and 424 x 240 (the ``full`` profile's settings) in the
degraded-mode scenes (``scenes.DEGRADED_SCENES``) with the slow-down policy off and on, the policy on
under a named trigger, plus L0 clean drives in the three scene categories with the policy on (the
check that the trigger never fires on a clean drive). Trial j of a degraded scene is the degraded-mode
table's trial j (scene seed j, its first start-goal pair); L0 trial i is Table V's (``trial_scene(i)``).
The policy-off trials do not depend on the trigger and are shared by every trigger.

Records are cached in ``--cache`` (one compact line per trial), so a study can be run in parts
(``--parts off``, then ``--parts on,l0``) and a last call with every part only aggregates. ``--out``
gets a small JSON: the trigger's settings, the table (scene x policy), the L0 check and one line per
trial. Run it on one core, e.g.::

    nice -n 19 .venv/bin/python -m glareguard.evaluation.degraded_study --trigger path \\
        --n 10 --l0-n 5 --out docs/degraded-mode/path.json
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from glareguard.evaluation.jobs import TrialSpec
from glareguard.evaluation.plan import trial_scene
from glareguard.evaluation.runner import run_specs
from glareguard.evaluation.scenes import DEGRADED_SCENES
from glareguard.evaluation.tables import summarize
from glareguard.sim import SCENES


def _path_trigger(on_ratio: str, off_ratio: str, release_frames: int) -> tuple[str, ...]:
    """The path trigger's overrides (1.2 m x 0.6 m path, EMA alpha 0.2) with these thresholds; the
    numbers stay strings so a name's overrides, and the cached trial keys, never change spelling."""
    return (
        "degraded.trigger=path",
        "degraded.alpha=0.2",
        f"degraded.on_ratio={on_ratio}",
        f"degraded.off_ratio={off_ratio}",
        "degraded.path_length_m=1.2",
        "degraded.path_half_width_m=0.3",
        f"degraded.release_frames={release_frames}",
    )


# Named triggers as fusion overrides; every degraded.* field the trigger uses is set, so a name means
# the same whatever the library defaults are.
TRIGGERS: dict[str, tuple[str, ...]] = {
    # Discussion C as shipped: share of valid pixels with R < tau_R, EMA, on 0.5 / off 0.35.
    "image": (
        "degraded.trigger=image",
        "degraded.alpha=0.2",
        "degraded.on_ratio=0.5",
        "degraded.off_ratio=0.35",
        "degraded.denominator=valid",
        "degraded.release_frames=0",
    ),
    # Path trigger, thresholds of the first closed-loop try (flickers: a pause at every flicker).
    "path-0.05": _path_trigger("0.05", "0.035", 0),
    # On 0.1 with a 2 s release delay (60 camera frames): calibrated for the model shipped until
    # 2026-12-25, silent with the table-top model.
    "path-0.1": _path_trigger("0.1", "0.07", 60),
    # The library default: the path trigger re-calibrated for the table-top model (on 0.05, 2 s release).
    "path": _path_trigger("0.05", "0.035", 60),
}
WIDTH, HEIGHT = 424, 240
MIN_DISTANCE_M, MAX_DISTANCE_M = 4.0, 9.0
PARTS = ("off", "on", "l0")
# What a cached record keeps (the pixel samples and maps of run_spec's records are left out).
KEEP = (
    "key",
    "glare",
    "scene",
    "scene_seed",
    "slowdown",
    "overrides",
    "outcome",
    "time_s",
    "distance_m",
    "optimal_m",
    "grid_path_m",
    "stops",
    "replans",
    "plan_failures",
    "clears",
    "recoveries",
    "degraded_time_s",
    "trigger_time_s",
    "pause_time_s",
    "FOR",
    "FSR",
    "obstacle_recall",
    "low_ratio_mean",
    "wall_s",
    # what run_specs checks on resume: without them every cached trial would be run again
    "model_sha256",
    "settings_sha256",
)


def _spec(glare: str, scene: str, seed: int, slowdown: bool, overrides: tuple[str, ...]) -> TrialSpec:
    return TrialSpec(
        glare=glare,
        method="drm_rgf",
        scene=scene,
        scene_seed=seed,
        fusion_overrides=overrides,
        slowdown=slowdown,
        width=WIDTH,
        height=HEIGHT,
        min_distance_m=MIN_DISTANCE_M,
        max_distance_m=MAX_DISTANCE_M,
    )


def study_specs(
    overrides: tuple[str, ...], n: int, l0_n: int, scenes: Sequence[str] = DEGRADED_SCENES
) -> dict[str, list[TrialSpec]]:
    """Specs per part: ``off`` / ``on`` (scene-major, seed j = trial j) and ``l0`` (3 x ``l0_n``)."""
    return {
        "off": [_spec("L2", sc, j, False, ()) for sc in scenes for j in range(n)],
        "on": [_spec("L2", sc, j, True, overrides) for sc in scenes for j in range(n)],
        "l0": [_spec("L0", *trial_scene(i), True, overrides) for i in range(len(SCENES) * l0_n)],
    }


def compact(rec: dict[str, Any]) -> dict[str, Any]:
    """The fields of a run_spec record that the study keeps (NaN -> None)."""
    out = {k: rec.get(k) for k in KEEP}
    if "error" in rec:
        out["error"] = rec["error"]
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in out.items()}


def summary(recs: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """tables.summarize plus time in slow-down (% of trial time), pause time and the mean ratio."""
    ok = [r for r in recs if "error" not in r]
    if not ok:
        return {"trials": 0}
    nan = math.nan
    fix = [{k: (nan if v is None else v) for k, v in r.items()} for r in ok]
    s = summarize(fix)
    s["slowdown_share_pct"] = 100.0 * sum(r["degraded_time_s"] for r in ok) / sum(r["time_s"] for r in ok)
    s["trials_with_slowdown"] = sum(r["degraded_time_s"] > 0.0 for r in ok)
    s["pause_time_s"] = sum(r["pause_time_s"] for r in ok) / len(ok)
    s["timeouts"] = sum(r["outcome"] == "timeout" for r in ok)
    lr = [r["low_ratio_mean"] for r in ok if r.get("low_ratio_mean") is not None]
    s["ratio_mean"] = sum(lr) / len(lr) if lr else None
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in s.items()}


def build_result(
    trigger: str,
    overrides: tuple[str, ...],
    specs: dict[str, list[TrialSpec]],
    records: dict[str, dict[str, Any]],
    command: str,
) -> dict[str, Any]:
    """The study's JSON: table[scene][off|on], l0[category], per-trial lines, missing count."""

    def recs(part: str, scene: str) -> list[dict[str, Any]]:
        return [records[s.key] for s in specs[part] if s.scene == scene and s.key in records]

    scenes = list(dict.fromkeys(s.scene for s in specs["off"]))
    table = {sc: {p: summary(recs(p, sc)) for p in ("off", "on")} for sc in scenes}
    l0 = {cat: summary(recs("l0", cat)) for cat in SCENES}
    l0_all = summary([records[s.key] for s in specs["l0"] if s.key in records])
    wanted = [s.key for p in PARTS for s in specs[p]]
    try:
        rev = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=False
        ).stdout.strip()
    except OSError:
        rev = ""
    return {
        "trigger": trigger,
        "fusion_overrides": list(overrides),
        "command": command,
        "code": rev,
        "setup": {
            "method": "drm_rgf (shipped model, paper rule, tau_R 0.3)",
            "glare": "L2 (degraded scenes), L0 (clean drives)",
            "resolution": f"{WIDTH}x{HEIGHT}",
            "start_goal_m": [MIN_DISTANCE_M, MAX_DISTANCE_M],
            "slowdown_policy": "glareguard.navsim SlowdownSettings defaults (0.15 m/s, 2 s pause + sweep)",
        },
        "table": table,
        "l0": {"per_category": l0, "all": l0_all},
        "missing_trials": sum(k not in records for k in wanted),
        "trials": [records[k] for k in wanted if k in records],
    }


def _load(cache: Path) -> dict[str, dict[str, Any]]:
    done: dict[str, dict[str, Any]] = {}
    if cache.exists():
        for line in cache.read_text(encoding="utf-8").splitlines():
            if line.strip():
                rec = json.loads(line)
                if "error" not in rec:
                    done[rec["key"]] = rec
    return done


def _print(result: dict[str, Any]) -> None:
    print(f"trigger {result['trigger']}: {' '.join(result['fusion_overrides'])}")
    print("scene         policy  success%  coll  timeouts  t_goal_s  slowdown%  N")
    for sc, row in result["table"].items():
        for p, s in row.items():
            if s.get("trials"):
                tg = s["time_to_goal_s"]
                print(
                    f"{sc:13s} {p:6s} {s['success']:8.1f} {s['collisions']:5d} {s['timeouts']:9d} "
                    f"{tg if tg is None else round(tg, 1)!s:>9} {s['slowdown_share_pct']:9.1f} {s['trials']:3d}"
                )
    for cat, s in result["l0"]["per_category"].items():
        if s.get("trials"):
            print(
                f"L0 {cat:10s} on     {s['success']:8.1f} {s['collisions']:5d} {s['timeouts']:9d} "
                f"{'':>9} {s['slowdown_share_pct']:9.1f} {s['trials']:3d}"
            )


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: see the module docstring."""
    ap = argparse.ArgumentParser(prog="python -m glareguard.evaluation.degraded_study", description=__doc__)
    ap.add_argument("--trigger", choices=sorted(TRIGGERS), default="path")
    ap.add_argument("--set", action="append", default=[], help="extra fusion override a.b=value")
    ap.add_argument("--n", type=int, default=10, help="trials per degraded scene and policy")
    ap.add_argument("--l0-n", type=int, default=5, help="L0 trials per scene category")
    ap.add_argument("--scenes", default=",".join(DEGRADED_SCENES))
    ap.add_argument("--parts", default=",".join(PARTS), help="which trials to run: off,on,l0")
    ap.add_argument("--cache", type=Path, default=Path("out/degraded-study/records.jsonl"))
    ap.add_argument("--out", type=Path, help="JSON result (every requested part, from the cache)")
    args = ap.parse_args(argv)
    scenes = [s for s in args.scenes.split(",") if s]
    parts = [p for p in args.parts.split(",") if p]
    if any(s not in DEGRADED_SCENES for s in scenes) or any(p not in PARTS for p in parts):
        ap.error(f"--scenes from {DEGRADED_SCENES}, --parts from {PARTS}")
    if args.n < 1 or args.l0_n < 0:
        ap.error("--n must be >= 1 and --l0-n >= 0")
    overrides = TRIGGERS[args.trigger] + tuple(args.set)
    name = args.trigger + ("+" + ",".join(args.set) if args.set else "")
    specs = study_specs(overrides, args.n, args.l0_n, scenes)
    for p in PARTS:
        if p not in parts:
            specs[p] = []
    args.cache.parent.mkdir(parents=True, exist_ok=True)
    done = _load(args.cache)
    todo = [s for p in PARTS for s in specs[p]]
    t0 = time.perf_counter()
    with args.cache.open("a", encoding="utf-8") as fh:

        def save(rec: dict[str, Any]) -> None:
            fh.write(json.dumps(compact(rec)) + "\n")
            fh.flush()

        raw = run_specs(todo, 1, done, save, f"degraded study {name}")
    records = {k: compact(v) for k, v in raw.items()}
    command = "python -m glareguard.evaluation.degraded_study " + " ".join(
        shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv)
    )
    result = build_result(name, overrides, specs, records, command)
    result["wall_s_this_call"] = time.perf_counter() - t0
    _print(result)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=1) + "\n", encoding="utf-8")
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
