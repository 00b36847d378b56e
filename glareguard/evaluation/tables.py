"""Aggregate trial records into the paper's tables (the dict layout of ``results.json``).

Per setting: FOR, FSR and obstacle recall are means over trials of the final map's scores; emergency
stops per 10 m, success rate and collisions come from ``glareguard.navsim.metrics``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from glareguard import metrics
from glareguard.evaluation.jobs import TrialSpec, measured_current_trigger
from glareguard.evaluation.paper import TABLE_V as PAPER_V
from glareguard.evaluation.plan import TABLE_V_METHODS, EvalPlan
from glareguard.navsim import metrics as nav
from glareguard.navsim.trial import TrialResult

Record = dict[str, Any]


def as_trial(rec: Record) -> TrialResult:
    """A ``TrialResult`` (without trajectory) from a record, for the navigation metrics."""
    return TrialResult(
        outcome=rec["outcome"],
        time_s=rec["time_s"],
        distance_m=rec["distance_m"],
        optimal_length_m=rec["optimal_m"],
        stops=rec["stops"],
        replans=rec["replans"],
        plan_failures=rec["plan_failures"],
        clears=rec.get("clears", 0),
        degraded_time_s=rec["degraded_time_s"],
        pause_time_s=rec["pause_time_s"],
        trajectory=np.zeros((0, 3)),
        recoveries=rec.get("recoveries", 0),
    )


def _nanmean(values: Sequence[float]) -> float:
    arr = np.asarray([v for v in values if v is not None and not math.isnan(v)], np.float64)
    return float(arr.mean()) if arr.size else math.nan


def summarize(recs: Sequence[Record]) -> dict[str, Any]:
    """The Table V columns plus obstacle recall, collisions and the trial count for one setting."""
    trials = [as_trial(r) for r in recs]
    done = [t for t in trials if t.success]
    return {
        "FOR": _nanmean([r["FOR"] for r in recs]),
        "FSR": _nanmean([r["FSR"] for r in recs]),
        "obstacle_recall": _nanmean([r["obstacle_recall"] for r in recs]),
        "stops_per_10m": nav.stops_per_10m(trials),
        "success": nav.success_rate(trials),
        "collisions": nav.collisions(trials),
        "trials": len(recs),
        "time_to_goal_s": _nanmean([t.time_s for t in done]),
        "plr": _nanmean([nav.path_length_ratio(t) for t in done]),
        "clears_per_trial": _nanmean([float(r.get("clears", 0)) for r in recs]),
        "recoveries_per_trial": _nanmean([float(r.get("recoveries", 0)) for r in recs]),
    }


def _recs(records: dict[str, Record], specs: Sequence[TrialSpec]) -> list[Record]:
    return [records[s.key] for s in specs if s.key in records and "error" not in records[s.key]]


def reliability_quality(recs: Sequence[Record], tau_r: float) -> dict[str, float]:
    """AUPRC and F1 (at the model's tau_R: corrupted when 1 - R >= 1 - tau_R) over pooled pixel samples."""
    scores = np.concatenate([np.asarray(r.get("r_scores", []), np.float64) for r in recs] or [np.zeros(0)])
    labels = np.concatenate([np.asarray(r.get("r_labels", []), bool) for r in recs] or [np.zeros(0, bool)])
    if scores.size == 0 or not labels.any():
        return {"AUPRC": math.nan, "F1": math.nan, "pixels": int(scores.size)}
    return {
        "AUPRC": metrics.auprc(scores, labels),
        "F1": metrics.f1_at(scores, labels, 1.0 - tau_r),
        "pixels": int(scores.size),
        "corrupted_share": float(labels.mean()),
    }


def _evidence(recs: Sequence[Record], stream: str) -> dict[str, float]:
    # Pool per-trial rates weighted equally (each trial's rates already pool its frames).
    keys = ("hole_rate", "spike_rate", "rmse_m")
    return {k: _nanmean([r[stream][k] for r in recs]) for k in keys}


def paired_table(
    base: Sequence[Record], drm: Sequence[Record], base_name: str = "baseline_tsdf"
) -> dict[str, Any]:
    """Table IX: PLR, time to goal and detour rate over trials both methods completed, plus global success."""
    a = [as_trial(r) for r in base]
    b = [as_trial(r) for r in drm]
    pairs = nav.paired(a, b)
    out: dict[str, Any] = {"paired_trials": len(pairs)}
    for name, idx, group in ((base_name, 0, a), ("drm_rgf", 1, b)):
        sel = [p[idx] for p in pairs]
        plr = nav.mean_std([nav.path_length_ratio(t) for t in sel])
        ttg = nav.mean_std([t.time_s for t in sel])
        out[name] = {
            "plr_mean": plr[0],
            "plr_std": plr[1],
            "time_mean_s": ttg[0],
            "time_std_s": ttg[1],
            "detour_rate": 100.0 * sum(nav.is_detour(t) for t in sel) / len(sel) if sel else math.nan,
            "global_success": nav.success_rate(group),
        }
    return out


def build_tables(plan: EvalPlan, records: dict[str, Record], tau_r: float) -> dict[str, Any]:
    """Every table as nested dicts (the ``results.json`` layout, minus profile / runtime / honesty)."""
    levels = sorted({lv for lv, _ in plan.table_v})
    table_v: dict[str, dict[str, Any]] = {lv: {} for lv in levels}
    for (lv, m), specs in plan.table_v.items():
        table_v[lv][m] = summarize(_recs(records, specs))
    table_iii = {
        lv: {
            "raw": _evidence(_recs(records, plan.table_v[(lv, "drm_rgf")]), "raw_evidence"),
            "drm": _evidence(_recs(records, plan.table_v[(lv, "drm_rgf")]), "accepted_evidence"),
        }
        for lv in levels
    }
    table_iv = {}
    for label, specs in plan.table_iv.items():
        recs = _recs(records, specs)
        table_iv[label] = {**reliability_quality(recs, tau_r), **summarize(recs)}
    table_vi = {label: summarize(_recs(records, specs)) for label, specs in plan.table_vi.items()}
    table_vii = {
        f"lambda={lam},tau_r={tau}": {"lambda": lam, "tau_r": tau, **summarize(_recs(records, specs))}
        for (lam, tau), specs in plan.table_vii.items()
    }
    table_viii: dict[str, dict[str, Any]] = {}
    for (sc, m), specs in plan.table_viii.items():
        table_viii.setdefault(sc, {})[m] = summarize(_recs(records, specs))
    table_ix = paired_table(
        _recs(records, plan.table_v[("L2", "baseline_tsdf")]), _recs(records, plan.table_v[("L2", "drm_rgf")])
    )

    def degraded_table(group: dict[tuple[str, bool], list[TrialSpec]]) -> dict[str, dict[str, Any]]:
        out: dict[str, dict[str, Any]] = {}
        for (sc, sd), specs in group.items():
            recs = _recs(records, specs)
            s = summarize(recs)
            s["degraded_share"] = _nanmean([r["degraded_time_s"] / max(r["time_s"], 1e-9) for r in recs])
            s["low_ratio_mean"] = _nanmean([r["low_ratio_mean"] for r in recs])
            s["pause_time_s"] = _nanmean([r["pause_time_s"] for r in recs])
            out.setdefault(sc, {})["with" if sd else "without"] = s
        return out

    degraded = degraded_table(plan.degraded)
    degraded_oracle = degraded_table(plan.degraded_oracle)
    degraded_l0 = {m: l0_trigger_check(records, specs) for m, specs in plan.trigger_check_specs().items()}
    # Table IX against every baseline (the paper pairs with TSDF only; when it never finishes, nothing pairs).
    drm_l2 = _recs(records, plan.table_v[("L2", "drm_rgf")])
    table_ix_all = {
        m: paired_table(_recs(records, plan.table_v[("L2", m)]), drm_l2, m)
        for (lv, m) in plan.table_v
        if lv == "L2" and m in TABLE_V_METHODS and m != "drm_rgf"
    }
    table_v_open: dict[str, dict[str, Any]] = {}
    for (lv, m), specs in plan.table_v_open.items():
        recs = _recs(records, specs)
        table_v_open.setdefault(lv, {})[m] = {
            "FOR": _nanmean([r["FOR"] for r in recs]),
            "FSR": _nanmean([r["FSR"] for r in recs]),
            "obstacle_recall": _nanmean([r["obstacle_recall"] for r in recs]),
            "trials": len(recs),
        }
    return {
        "table_v_open_loop": table_v_open,
        "table_iii": table_iii,
        "table_iv": table_iv,
        "table_v": table_v,
        "table_vi": table_vi,
        "table_vii": table_vii,
        "table_viii": table_viii,
        "table_ix": table_ix,
        "table_ix_all_baselines": table_ix_all,
        "degraded": degraded,
        "degraded_oracle": degraded_oracle,
        "degraded_l0": degraded_l0,
    }


def l0_trigger_check(records: dict[str, Record], specs: Sequence[TrialSpec]) -> dict[str, Any]:
    """``trigger_check`` over the records that ran the trigger their spec resolves to now.

    A policy-off record stays valid when the trigger's thresholds change (its trial is the same), but
    its ``trigger_time_s`` was measured with the thresholds of its run (``trigger_settings``): those
    records are left out and counted in ``other_trigger``, never reported as this trigger's time.
    """
    kept: list[Record] = []
    other = 0
    for spec, rec in ((s, records[s.key]) for s in specs if s.key in records):
        if "error" in rec:
            continue
        if measured_current_trigger(spec, rec):
            kept.append(rec)
        else:
            other += 1
    return {**trigger_check(kept), "other_trigger": other}


def trigger_check(recs: Sequence[Record]) -> dict[str, Any]:
    """How much of clean drives the degraded-mode trigger was on (the policy need not be enabled).

    ``trigger_share_pct``: time with the trigger on over all trial time, in %; ``trials_with_trigger``:
    trials in which it was ever on; both NaN / None for records made before ``trigger_time_s`` existed.
    """
    timed = [r for r in recs if r.get("trigger_time_s") is not None]
    total = sum(r["time_s"] for r in timed)
    return {
        "trigger_share_pct": 100.0 * sum(r["trigger_time_s"] for r in timed) / total
        if total > 0
        else math.nan,
        "trials_with_trigger": sum(r["trigger_time_s"] > 0.0 for r in timed) if timed else None,
        "trials": len(timed),
    }


# Issue 15: a baseline whose L2 FOR is far below the paper's means the simulator is too easy on it.
BASELINE_FOR_TOLERANCE = 0.5


def honesty_checks(table_v: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """The report's sanity checks on the simulator: L0 every FOR <= 0.02; L2 baseline TSDF FOR in
    [0.25, 0.55]; L2 every baseline's FOR within +-50 % of the paper's Table V."""
    checks: list[dict[str, Any]] = []
    for m, row in table_v.get("L0", {}).items():
        v = row["FOR"]
        checks.append({"check": f"L0 {m} FOR <= 0.02", "value": v, "passed": bool(v <= 0.02)})
    l2 = table_v.get("L2", {})
    if "baseline_tsdf" in l2:
        v = l2["baseline_tsdf"]["FOR"]
        checks.append(
            {"check": "L2 baseline_tsdf FOR in [0.25, 0.55]", "value": v, "passed": bool(0.25 <= v <= 0.55)}
        )
    tol = BASELINE_FOR_TOLERANCE
    for m, paper_row in PAPER_V["L2"].items():
        if m == "drm_rgf" or m not in l2:
            continue
        v, ref = l2[m]["FOR"], paper_row[0]
        lo, hi = ref * (1 - tol), ref * (1 + tol)
        checks.append(
            {
                "check": f"L2 {m} FOR within +-50 % of the paper's {ref:.3f} ([{lo:.3f}, {hi:.3f}])",
                "value": v,
                "passed": bool(lo <= v <= hi),
            }
        )
    return checks


def goal_checks(table_v: dict[str, dict[str, Any]], method: str = "drm_rgf") -> list[dict[str, Any]]:
    """The project's goals for DRM+RGF at L2 (full profile); ``method`` picks the update-rule row."""
    row = table_v.get("L2", {}).get(method)
    if row is None:
        return []
    goals = (
        ("FOR <= 0.03", row["FOR"], row["FOR"] <= 0.03),
        ("FSR >= 0.93", row["FSR"], row["FSR"] >= 0.93),
        ("obstacle recall >= 0.95", row["obstacle_recall"], row["obstacle_recall"] >= 0.95),
        ("success >= 95 %", row["success"], row["success"] >= 95.0),
        ("stops/10 m <= 0.5", row["stops_per_10m"], row["stops_per_10m"] <= 0.5),
        ("zero collisions", row["collisions"], row["collisions"] == 0),
    )
    return [{"goal": g, "value": v, "met": bool(ok)} for g, v, ok in goals]
