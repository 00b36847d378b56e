import math

import pytest

from glareguard.errors import ConfigError, InputError
from glareguard.evaluation.plan import build_plan, trial_scene
from glareguard.evaluation.profiles import get_profile
from glareguard.evaluation.report import render
from glareguard.evaluation.scenes import build_scene
from glareguard.evaluation.tables import build_tables, goal_checks, honesty_checks, summarize
from glareguard.services.fusion.settings import DegradedSettings


def rec(key, outcome="success", dist=10.0, opt=8.0, stops=0, FOR=0.01, FSR=0.9, rec_=0.95, t=20.0, **kw):
    base = {
        "key": key,
        "outcome": outcome,
        "time_s": t,
        "distance_m": dist,
        "optimal_m": opt,
        "stops": stops,
        "replans": 3,
        "plan_failures": 0,
        "degraded_time_s": 0.0,
        "pause_time_s": 0.0,
        "FOR": FOR,
        "FSR": FSR,
        "obstacle_recall": rec_,
        "low_ratio_mean": 0.1,
        "raw_evidence": {"hole_rate": 40.0, "spike_rate": 20.0, "rmse_m": 0.8},
        "accepted_evidence": {"hole_rate": 50.0, "spike_rate": 2.0, "rmse_m": 0.1},
    }
    base.update(kw)
    return base


def test_summarize_hand_computed():
    recs = [
        rec("a", stops=1, FOR=0.1),
        rec("b", outcome="collision", dist=5.0, stops=2, FOR=0.3),
        rec("c", dist=8.0),
    ]
    s = summarize(recs)
    assert s["FOR"] == pytest.approx((0.1 + 0.3 + 0.01) / 3)
    assert s["stops_per_10m"] == pytest.approx(10 * 3 / 23)
    assert s["success"] == pytest.approx(200 / 3)
    assert s["collisions"] == 1 and s["trials"] == 3
    assert s["plr"] == pytest.approx((1.25 + 1.0) / 2)


def test_checks():
    tv = {
        "L0": {"m": {"FOR": 0.01}, "n": {"FOR": 0.03}},
        "L2": {
            "baseline_tsdf": {"FOR": 0.3},
            "validity_gating": {"FOR": 0.125},  # paper 0.350: band [0.175, 0.525]
            "temporal_rejection": {"FOR": 0.137},  # paper 0.245: band [0.1225, 0.3675]
            "drm_rgf": {"FOR": 0.9},  # the method is not a baseline: no band
        },
    }
    res = {c["check"]: c["passed"] for c in honesty_checks(tv)}
    assert res == {
        "L0 m FOR <= 0.02": True,
        "L0 n FOR <= 0.02": False,
        "L2 baseline_tsdf FOR in [0.25, 0.55]": True,
        "L2 baseline_tsdf FOR within +-50 % of the paper's 0.432 ([0.216, 0.648])": True,
        "L2 validity_gating FOR within +-50 % of the paper's 0.350 ([0.175, 0.525])": False,
        "L2 temporal_rejection FOR within +-50 % of the paper's 0.245 ([0.122, 0.367])": True,
    }
    row = {
        "FOR": 0.02,
        "FSR": 0.95,
        "obstacle_recall": 0.9,
        "success": 100.0,
        "stops_per_10m": 0.1,
        "collisions": 0,
    }
    met = {g["goal"]: g["met"] for g in goal_checks({"L2": {"drm_rgf": row}})}
    assert (
        met["obstacle recall >= 0.95"] is False
        and met["FOR <= 0.03"] is True
        and met["zero collisions"] is True
    )


def test_plan_shares_trials_between_tables():
    prof = get_profile("tiny", trials_v=3, trials_viii=2)
    plan = build_plan(prof, None)
    assert trial_scene(4) == ("glass", 1)
    keys_v = {s.key for s in plan.table_v[("L2", "drm_rgf")]}
    keys_viii = {
        s.key for sc in ("corridor", "glass", "window") for s in plan.table_viii[(sc, "drm_rgf")][:1]
    }
    assert keys_viii == keys_v  # Table VIII's first trial per scene is Table V's trial
    all_keys = [s.key for s in plan.all_specs()]
    assert len(all_keys) == len(set(all_keys))
    assert any(s.keep_maps for s in plan.all_specs())


def test_tables_and_report_from_fake_records(tmp_path):
    prof = get_profile("tiny")
    plan = build_plan(prof, None)
    records = {s.key: rec(s.key) for s in plan.all_specs()}
    tables = build_tables(plan, records, 0.3)
    assert set(tables["table_v"]) == {"L0", "L1", "L2"}
    assert tables["table_v"]["L2"]["drm_rgf"]["trials"] == 1
    assert tables["table_iii"]["L2"]["drm"]["spike_rate"] == 2.0
    assert tables["table_ix"]["paired_trials"] == 1
    # The open-loop Table V covers every (level, method) with the same trials as the closed loop.
    assert set(tables["table_v_open_loop"]) == {"L0", "L1", "L2"}
    assert tables["table_v_open_loop"]["L2"]["baseline_tsdf"]["trials"] == 1
    assert all(s.open_loop for specs in plan.table_v_open.values() for s in specs)
    results = {
        "profile": "tiny",
        "model": {"path": "m.onnx", "model_id": "m", "tau_r": 0.3},
        "config": {
            "width": 8,
            "height": 6,
            "workers": 1,
            "trials_run": len(records),
            "trials_run_this_call": 2,
        },
        **tables,
        "table_x": {
            "frames": 5,
            "threads": 2,
            "drm_ms": 7.0,
            "methods": {"drm_rgf": {"costmap_ms": 3.0, "total_ms": 10.0, "fps": 100.0, "overhead_pct": 5.0}},
        },
        "honesty": honesty_checks(tables["table_v"]),
        "goals": goal_checks(tables["table_v"]),
        "goals_rate_rule": goal_checks(tables["table_v"], "drm_rgf:rate"),
        "protocol": ["p"],
        "wall_s": 60.0,
    }
    md = render(results, "glareguard eval --profile tiny", {})
    assert "(this call ran 2 trials; the others are records of earlier runs" in md
    for title in (
        "Table III",
        "Table IV",
        "Table V",
        "Table VI",
        "Table VII",
        "Table VIII",
        "Table IX",
        "Table X",
        "Degraded",
    ):
        assert title in md
    assert "**FAIL**" in md  # fake L2 baseline FOR 0.01 is outside [0.25, 0.55]
    assert "0.010 (0.432)" in md  # ours (paper)
    assert "Table V, open loop" in md
    # Our named update rule gets its own Table V rows and its own goal column.
    assert tables["table_v"]["L2"]["drm_rgf:rate"]["trials"] == 1
    assert "DRM+RGF, `rate` rule" in md and "| Goal | Paper rule | Met | `rate` rule | Met |" in md
    assert "false_obstacle_rate" in md  # definitions printed from the code
    assert "Clean L0 drives (DRM+RGF): trigger time not measured with the current trigger" in md  # no field


def test_profiles_and_scenes():
    assert get_profile("full").trials_v >= 20
    assert get_profile("quick", workers=1).workers == 1
    with pytest.raises(ConfigError):
        get_profile("nope")
    with pytest.raises(InputError):
        build_scene("nope", 0, "L2")
    scene, prof = build_scene("mirror", 0, "L2")
    assert prof is not None and prof.glass_refl_t == 0.1
    base, _ = build_scene("corridor", 0, "L2")
    assert len(scene.glass) == len(base.glass) + 1
    occ_m, _ = scene.reference_occupancy()
    occ_b, _ = base.reference_occupancy()
    assert occ_m.sum() >= occ_b.sum() and not math.isnan(float(occ_m.sum()))


def test_runner_deadline_in_the_past_runs_nothing_and_keeps_done():
    from glareguard.evaluation.jobs import TrialSpec
    from glareguard.evaluation.runner import run_specs

    spec = TrialSpec("L0", "validity_gating", "window", 0)
    done = {"x": {"key": "x"}, "bad": {"key": "bad", "error": "boom"}}
    out = run_specs([spec], 1, done, deadline_unix_s=0.0)
    assert out == {"x": {"key": "x"}}  # error records are retried, never reported as results


def test_l0_trigger_check_from_table_v_records():
    from glareguard.evaluation.tables import trigger_check

    assert trigger_check([rec("a", t=20.0, trigger_time_s=0.0), rec("b", t=10.0, trigger_time_s=0.0)]) == {
        "trigger_share_pct": 0.0,
        "trials_with_trigger": 0,
        "trials": 2,
    }
    c = trigger_check([rec("a", t=20.0, trigger_time_s=3.0), rec("b", t=10.0, trigger_time_s=0.0)])
    assert c["trigger_share_pct"] == pytest.approx(10.0) and c["trials_with_trigger"] == 1
    old = trigger_check([rec("a")])  # a record from before the field: not measured, not "0 %"
    assert math.isnan(old["trigger_share_pct"]) and old["trials_with_trigger"] is None and old["trials"] == 0

    prof = get_profile("tiny")
    plan = build_plan(prof, None)
    now = DegradedSettings().model_dump(mode="json")
    records = {s.key: rec(s.key, trigger_time_s=0.0, trigger_settings=now) for s in plan.all_specs()}
    first_l0 = plan.table_v[("L0", "drm_rgf")][0].key
    records[first_l0]["trigger_time_s"] = 2.0
    tables = build_tables(plan, records, 0.3)
    assert set(tables["degraded_l0"]) == {"drm_rgf", "drm_rgf:rate"}
    assert tables["degraded_l0"]["drm_rgf"]["trials_with_trigger"] == 1
    assert tables["degraded_l0"]["drm_rgf:rate"]["trigger_share_pct"] == 0.0
    assert tables["degraded_l0"]["drm_rgf"]["other_trigger"] == 0
    # a record measured with other thresholds is not this trigger's time, whatever it says
    records[first_l0]["trigger_settings"] = {**now, "on_ratio": 0.1, "off_ratio": 0.07}
    c = build_tables(plan, records, 0.3)["degraded_l0"]["drm_rgf"]
    n = len(plan.table_v[("L0", "drm_rgf")])
    assert c["other_trigger"] == 1 and c["trials"] == n - 1 and not c["trials_with_trigger"]
