"""``report.md``: every table in the paper's layout with the paper's numbers beside ours, definitions, checks.

Cells read ``ours (paper)``. Every number of ours comes from ``results.json``; the paper's come from
``glareguard.evaluation.paper``. Metric definitions are printed from the docstrings of
``glareguard.metrics`` and ``glareguard.navsim.metrics``, so they cannot drift from the code.
"""

from __future__ import annotations

import inspect
import math
from typing import Any

from glareguard import metrics
from glareguard.evaluation import paper
from glareguard.evaluation.plan import TABLE_V_EXTRA, TABLE_V_METHODS, TABLE_VIII_METHODS
from glareguard.evaluation.scenes import __doc__ as SCENES_DOC
from glareguard.navsim import metrics as nav

EXTRA_LABELS = {"drm_rgf:rate": "DRM+RGF, `rate` rule (ours, not in the paper)"}


def _f(v: Any, digits: int = 3) -> str:
    if v is None:
        return "—"
    if isinstance(v, float) and math.isnan(v):
        return "n/a"
    if isinstance(v, int | bool):
        return str(int(v))
    return f"{v:.{digits}f}"


def _cell(ours: Any, ref: Any, digits: int = 3) -> str:
    return f"{_f(ours, digits)} ({_f(ref, digits)})" if ref is not None else _f(ours, digits)


def _doc(fn: Any) -> str:
    doc = inspect.getdoc(fn)
    return " ".join(doc.split()) if doc else ""


def definitions() -> list[str]:
    lines = ["## Metric definitions (printed from the code)", ""]
    lines.append("From `glareguard.metrics`:")
    lines.append("")
    for name, text in metrics.DEFINITIONS.items():
        lines.append(f"- **{name}**: {text}")
    core: tuple[Any, ...] = (
        metrics.depth_corruption_stats,
        metrics.false_obstacle_rate,
        metrics.free_space_recall,
        metrics.obstacle_recall,
        metrics.auprc,
        metrics.f1_at,
    )
    for fn in core:
        lines.append(f"- `{fn.__name__}`: {_doc(fn)}")
    lines += ["", "From `glareguard.navsim.metrics`:", ""]
    navs: tuple[Any, ...] = (
        nav.stops_per_10m,
        nav.success_rate,
        nav.collisions,
        nav.path_length_ratio,
        nav.is_detour,
        nav.paired,
    )
    for fn in navs:
        lines.append(f"- `{fn.__name__}`: {_doc(fn)}")
    lines.append("")
    return lines


def _row_v(s: dict[str, Any], p: tuple[float, ...] | None) -> str:
    pp = p if p is not None else (None, None, None, None)
    return (
        f"{_cell(s['FOR'], pp[0])} | {_cell(s['FSR'], pp[1])} | {_cell(s['obstacle_recall'], None)} | "
        f"{_cell(s['stops_per_10m'], pp[2], 2)} | {_cell(s['success'], pp[3], 1)} | {s['collisions']} | {s['trials']}"
    )


HDR_V = "FOR ↓ | FSR ↑ | Obstacle recall ↑ | Emerg. stops/10 m ↓ | Success (%) ↑ | Collisions | N"


def render(results: dict[str, Any], command: str, figures: dict[str, str]) -> str:
    """The whole report as markdown."""
    r = results
    out: list[str] = [
        f"# glareguard evaluation report — profile `{r['profile']}`",
        "",
        f"Made by: `{command}`",
        "",
        f"Model: `{r['model']['path']}` (model_id `{r['model']['model_id']}`, tau_R {r['model']['tau_r']}); "
        f"sensor {r['config']['width']}x{r['config']['height']}"
        f" ({', '.join(r['config'].get('rig', ['front']))} camera{'s' if len(r['config'].get('rig', ['front'])) > 1 else ''}); "
        f"{r['config']['workers']} worker(s); "
        f"wall time {r['wall_s'] / 60:.1f} min"
        + (
            f" (this call ran {r['config']['trials_run_this_call']} trials; the others are records of earlier "
            "runs, reused for the same model bytes and settings)"
            if r["config"].get("trials_run_this_call") is not None
            and r["config"]["trials_run_this_call"] < r["config"]["trials_run"]
            else ""
        )
        + f"; {r['config']['trials_run']} of {r['config'].get('trials_planned', r['config']['trials_run'])} planned trials run"
        + (
            " (a deadline stopped the rest: see each table's N column)."
            if r["config"]["trials_run"] < r["config"].get("trials_planned", 0)
            else "."
        ),
        "",
        "Every cell reads **ours (paper)**. Ours are measured in closed loop on the simulator "
        "(`glareguard.sim`), the paper's on a real D435 robot; the paper does not report obstacle recall or collisions.",
        "",
    ]
    if r.get("failed_trials"):
        out += [f"**{len(r['failed_trials'])} trial(s) raised an error and are left out of the tables:**", ""]
        out += [f"- `{f['key']}`: {f['error']}" for f in r["failed_trials"]] + [""]
    # Honesty checks first: they decide whether the rest means anything.
    out += [
        "## Honesty checks (simulator sanity; a failure means the simulator must change, never the metric)",
        "",
    ]
    out += ["| Check | Value | Result |", "|---|---|---|"]
    for c in r["honesty"]:
        out.append(f"| {c['check']} | {_f(c['value'])} | {'PASS' if c['passed'] else '**FAIL**'} |")
    failed = [c for c in r["honesty"] if not c["passed"]]
    out += [
        "",
        f"**{len(failed)} of {len(r['honesty'])} honesty checks FAILED.**"
        if failed
        else "All honesty checks passed.",
        "",
    ]
    rate_goals = {g["goal"]: g for g in r.get("goals_rate_rule") or []}
    out += [
        "## Goals for DRM+RGF at L2 (the project's targets; binding on the full profile)",
        "",
        "DRM+RGF with the paper's update rule (Eq. 3-4) is the binding row; beside it the same estimator "
        "and gate with our `rate` rule (`services/fusion/rules.py`), the rule `deploy/fusion.yaml` ships.",
        "",
        "| Goal | Paper rule | Met | `rate` rule | Met |",
        "|---|---|---|---|---|",
    ]
    for g in r["goals"]:
        q = rate_goals.get(g["goal"])
        qv, qm = (_f(q["value"]), "yes" if q["met"] else "no") if q else ("-", "-")
        out.append(f"| {g['goal']} | {_f(g['value'])} | {'yes' if g['met'] else 'no'} | {qv} | {qm} |")
    out.append("")

    # Table III
    out += [
        "## Table III — Accepted depth-evidence corruption",
        "",
        "Evidence streams of the DRM+RGF trials of Table V: raw = every valid D435 pixel; DRM-filtered = the "
        "pixels the RGF gate accepted (`engine.last_accepted_depth_m`). With `glareguard.metrics`' definitions a "
        "gated pixel has no accepted depth and so counts as a hole: gating trades spikes for holes, and the "
        "DRM-filtered hole rate cannot fall below the raw one. The paper's DRM-filtered hole rate does fall "
        "(45.2 -> 5.4 % at L2), so its definition of a hole in accepted evidence must differ; it is not stated.",
        "",
        "| Glare level | Evidence stream | Hole Rate (%) ↓ | Spike Rate (%) ↓ | RMSE (m) ↓ |",
        "|---|---|---|---|---|",
    ]
    for lv, row in r["table_iii"].items():
        for stream, label in (
            ("raw", "Raw D435 accepted evidence"),
            ("drm", "DRM-filtered accepted evidence"),
        ):
            s, p = row[stream], paper.TABLE_III[lv][stream]
            out.append(
                f"| {lv} | {label} | {_cell(s['hole_rate'], p[0], 1)} | {_cell(s['spike_rate'], p[1], 1)} | {_cell(s['rmse_m'], p[2])} |"
            )
    out.append("")

    # Table IV
    out += ["## Table IV — Reliability-target and reference-construction ablation (L2)", ""]
    if len(r["table_iv"]) <= 1:
        out += [
            "Only the default model was available: the ablation models (binary target, RGB-D only, "
            "temporal-filter reference) were not found next to the model, so their rows are not run.",
            "",
        ]
    out += [
        "| Target / input / reference setting | AUPRC ↑ | F1 ↑ | L2 FOR ↓ | L2 FSR ↑ | Obstacle recall ↑ | Stops/10 m ↓ | Success (%) ↑ | Collisions | N |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for label, s in r["table_iv"].items():
        p4: tuple[Any, ...] = paper.TABLE_IV.get(label) or (None,) * 6
        out.append(
            f"| {label} | {_cell(s['AUPRC'], p4[0])} | {_cell(s['F1'], p4[1])} | {_cell(s['FOR'], p4[2])} | {_cell(s['FSR'], p4[3])} | "
            f"{_f(s['obstacle_recall'])} | {_cell(s['stops_per_10m'], p4[4], 2)} | {_cell(s['success'], p4[5], 1)} | {s['collisions']} | {s['trials']} |"
        )
    out += [
        "",
        "AUPRC / F1: 1 - R against corrupted pixels (hole or spike vs the clean depth) on a random pixel sample "
        "of every frame of those trials; F1 at 1 - R >= 1 - tau_R.",
        "",
    ]

    # Table V
    out += [
        "## Table V — Costmap correctness and navigation performance",
        "",
        f"| Glare level | Method | {HDR_V} |",
        "|---|---|" + "---|" * 7,
    ]
    for lv, row in r["table_v"].items():
        for m in TABLE_V_METHODS:
            out.append(f"| {lv} | {paper.METHOD_LABELS[m]} | {_row_v(row[m], paper.TABLE_V[lv][m])} |")
        for m in TABLE_V_EXTRA:
            if m in row:
                out.append(f"| {lv} | {EXTRA_LABELS.get(m, m)} | {_row_v(row[m], None)} |")
    out.append("")
    if r.get("table_v_open_loop"):
        out += [
            "### Table V, open loop: mapping along the ideal-sensor path",
            "",
            "Each method maps the same trajectory (the one the ideal-sensor robot drove) without driving on "
            "its own map: FOR / FSR / recall at equal coverage. In closed loop a robot that its phantoms hold "
            "in place observes less, and re-observes the same cells from one viewpoint, which lowers its FOR; "
            "this table separates the map's corruption from that coupling. Informative only: the honesty "
            "checks use the closed-loop Table V.",
            "",
            "| Glare level | Method | FOR ↓ | FSR ↑ | Obstacle recall ↑ | N |",
            "|---|---|---|---|---|---|",
        ]
        for lv, rows in r["table_v_open_loop"].items():
            for m in TABLE_V_METHODS + TABLE_V_EXTRA:
                if m in rows:
                    s = rows[m]
                    label = paper.METHOD_LABELS.get(m) or EXTRA_LABELS.get(m, m)
                    out.append(
                        f"| {lv} | {label} | {_f(s['FOR'])} | {_f(s['FSR'])} | "
                        f"{_f(s['obstacle_recall'])} | {s['trials']} |"
                    )
        out.append("")
    if "fig3" in figures:
        out += [
            "### Fig. 3 — ours (top) beside the paper's Table V numbers (bottom)",
            "",
            f"![Fig. 3]({figures['fig3']})",
            "",
        ]
    if "fig4" in figures:
        out += [
            "### Fig. 4 — trajectory on the costmap, same L2 start-goal pair",
            "",
            "The paper shows a baseline detouring around glare-induced phantom obstacles while DRM+RGF drives "
            "an efficient path; ours is below (no paper image is available to reproduce).",
            "",
            f"![Fig. 4]({figures['fig4']})",
            "",
        ]

    # Table VI
    out += [
        "## Table VI — Fusion-variant ablation under L2 glare",
        "",
        "The last row is our named variant (`services/fusion/rules.py`, rule `rate`): reliability scales the "
        "update rate instead of capping the target (Eq. 3 caps a cell at its mean reliability). The paper's "
        "rule stays the default and is the Weighted+Gate row.",
        "",
        f"| Fusion variant | {HDR_V} |",
        "|---|" + "---|" * 7,
    ]
    for label, s in r["table_vi"].items():
        out.append(f"| {label} | {_row_v(s, paper.TABLE_VI.get(label))} |")
    out.append("")

    # Table VII
    out += [
        "## Table VII — Parameter sensitivity under L2 glare",
        "",
        f"| λ | τ_R | {HDR_V} |",
        "|---|---|" + "---|" * 7,
    ]
    for s in r["table_vii"].values():
        out.append(
            f"| {s['lambda']} | {s['tau_r']} | {_row_v(s, paper.TABLE_VII.get((s['lambda'], s['tau_r'])))} |"
        )
    out.append("")

    # Table VIII
    out += [
        "## Table VIII — Cross-condition evaluation (L2)",
        "",
        f"| Scene | Optical condition | Method | {HDR_V} |",
        "|---|---|---|" + "---|" * 7,
    ]
    for sc, row in r["table_viii"].items():
        for m in TABLE_VIII_METHODS:
            name, cond = paper.SCENE_LABELS[sc]
            out.append(
                f"| {name} | {cond} | {paper.METHOD_LABELS[m]} | {_row_v(row[m], paper.TABLE_VIII[sc][m])} |"
            )
    out.append("")

    # Table IX
    t9 = r["table_ix"]
    b, d = t9["baseline_tsdf"], t9["drm_rgf"]
    out += [
        "## Table IX — Paired completed-trial comparison under L2 glare",
        "",
        f"Paired trials (both completed): {t9['paired_trials']}.",
        "",
        "| Metric | Baseline TSDF | DRM+RGF | Paper (baseline / DRM+RGF) |",
        "|---|---|---|---|",
        f"| Paired PLR | {_f(b['plr_mean'], 2)} ± {_f(b['plr_std'], 2)} | {_f(d['plr_mean'], 2)} ± {_f(d['plr_std'], 2)} | {' / '.join(paper.TABLE_IX['Paired PLR'])} |",
        f"| Paired time-to-goal (s) | {_f(b['time_mean_s'], 1)} ± {_f(b['time_std_s'], 1)} | {_f(d['time_mean_s'], 1)} ± {_f(d['time_std_s'], 1)} | {' / '.join(paper.TABLE_IX['Paired time-to-goal'])} |",
        f"| Paired detour rate (%) | {_f(b['detour_rate'], 1)} | {_f(d['detour_rate'], 1)} | {' / '.join(paper.TABLE_IX['Paired detour rate'])} |",
        f"| Global success rate (%) | {_f(b['global_success'], 1)} | {_f(d['global_success'], 1)} | {' / '.join(paper.TABLE_IX['Global success rate'])} |",
        "",
    ]

    if r.get("table_ix_all_baselines"):
        out += [
            "Paired against every baseline (same start-goal pairs; only pairs both completed):",
            "",
            "| Baseline | Paired trials | PLR baseline | PLR DRM+RGF | Time baseline (s) | Time DRM+RGF (s) | Detour baseline (%) | Detour DRM+RGF (%) |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for m, t in r["table_ix_all_baselines"].items():
            bb, dd = t[m], t["drm_rgf"]
            out.append(
                f"| {paper.METHOD_LABELS[m]} | {t['paired_trials']} | {_f(bb['plr_mean'], 2)} ± {_f(bb['plr_std'], 2)} | "
                f"{_f(dd['plr_mean'], 2)} ± {_f(dd['plr_std'], 2)} | {_f(bb['time_mean_s'], 1)} ± {_f(bb['time_std_s'], 1)} | "
                f"{_f(dd['time_mean_s'], 1)} ± {_f(dd['time_std_s'], 1)} | {_f(bb['detour_rate'], 1)} | {_f(dd['detour_rate'], 1)} |"
            )
        out.append("")

    # Table X
    t10 = r["table_x"]
    out += [
        "## Table X — Runtime and computational overhead (this machine)",
        "",
        f"{t10['frames']} frames at 848x480, corridor L2; DRM-Net through ONNX Runtime CPU with {t10['threads']} threads; "
        "costmap update = the engine's whole `update` (projection, fusion, hysteresis, inflation) on Table II's 12 x 12 m window. "
        "Paper: Jetson Orin Nano, TensorRT FP16. Medians.",
        "",
        "| Method | DRM latency (ms) | Costmap update (ms) | Total (ms) | Throughput (FPS) | Relative overhead | Paper total (ms) |",
        "|---|---|---|---|---|---|---|",
    ]
    for m, s in t10["methods"].items():
        drm = _f(t10["drm_ms"], 1) if m == "drm_rgf" else "—"
        ptot = paper.TABLE_X.get(m, (None, None, None, None))[2]
        out.append(
            f"| {paper.METHOD_LABELS[m]} | {drm} | {_f(s['costmap_ms'], 1)} | {_f(s['total_ms'], 1)} | {_f(s['fps'], 1)} | {_f(s['overhead_pct'], 1)} % | {_f(ptot, 1)} |"
        )
    out.append("")

    # Degraded mode
    out += [
        "## Degraded sensing mode — slow-down trigger on / off (DRM+RGF, L2)",
        "",
        "Paper Discussion C proposes it; no paper numbers exist. " + " ".join((SCENES_DOC or "").split()),
        "",
        *_degraded_table(r["degraded"]),
    ]
    if r.get("degraded_oracle"):
        out += [
            "The same scenes with the oracle reliability (Eq. 1 from the clean depth) in place of DRM-Net, so "
            "that the trigger fires where the view really is unreliable:",
            "",
            *_degraded_table(r["degraded_oracle"]),
        ]
    for m, c in (r.get("degraded_l0") or {}).items():
        label = paper.METHOD_LABELS.get(m, m)
        other = c.get("other_trigger", 0)
        left_out = (
            f" {other} record(s) measured another trigger's thresholds and are not counted." if other else ""
        )
        if not c["trials"]:
            out.append(
                f"Clean L0 drives ({label}): trigger time not measured with the current trigger.{left_out}"
            )
            continue
        out.append(
            f"Clean L0 drives ({label}, Table V's trials, policy off): the trigger was on "
            f"{_f(c['trigger_share_pct'], 1)} % of the time, in {c['trials_with_trigger']} of {c['trials']} trials "
            f"(it must stay 0: a degraded mode that fires on clean drives only costs time).{left_out}"
        )
    if r.get("degraded_l0"):
        out.append("")
    out += definitions()
    out += ["## Protocol", "", *[f"- {line}" for line in r["protocol"]], ""]
    return "\n".join(out)


def _degraded_table(rows: dict[str, Any]) -> list[str]:
    """Markdown rows of the slow-down on/off comparison, one pair of rows per scene, then a blank line."""
    out = [
        "| Scene | Slow-down policy | Success (%) ↑ | Collisions | Time to goal (s) | Stops/10 m | FOR | Obstacle recall | Time in slow-down (%) | Mean trigger ratio | N |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for sc, row in rows.items():
        for key, label in (("without", "off"), ("with", "on")):
            s = row[key]
            out.append(
                f"| {sc} | {label} | {_f(s['success'], 1)} | {s['collisions']} | {_f(s['time_to_goal_s'], 1)} | {_f(s['stops_per_10m'], 2)} | "
                f"{_f(s['FOR'])} | {_f(s['obstacle_recall'])} | {_f(100 * s['degraded_share'], 1)} | {_f(s['low_ratio_mean'])} | {s['trials']} |"
            )
    out.append("")
    return out
