import json
import math

import pytest

from glareguard.evaluation import degraded_study as ds
from glareguard.evaluation.plan import build_plan
from glareguard.evaluation.profiles import get_profile
from glareguard.services.fusion.settings import FusionSettings
from glareguard.settings import apply_overrides


def _rec(spec, outcome="success", t=20.0, deg=0.0, **kw):
    base = {
        "key": spec.key,
        "glare": spec.glare,
        "scene": spec.scene,
        "scene_seed": spec.scene_seed,
        "slowdown": spec.slowdown,
        "overrides": list(spec.fusion_overrides),
        "outcome": outcome,
        "time_s": t,
        "distance_m": 8.0,
        "optimal_m": 8.0,
        "grid_path_m": 8.0,
        "stops": 0,
        "replans": 3,
        "plan_failures": 0,
        "clears": 0,
        "recoveries": 0,
        "degraded_time_s": deg,
        "pause_time_s": 0.0,
        "FOR": 0.1,
        "FSR": 0.9,
        "obstacle_recall": 0.8,
        "low_ratio_mean": 0.02,
        "wall_s": 1.0,
        "r_scores": [0.1] * 5,  # large fields of run_spec records that the cache drops
    }
    base.update(kw)
    return base


def test_every_named_trigger_is_valid_fusion_settings():
    for name, overrides in ds.TRIGGERS.items():
        data = apply_overrides(FusionSettings().model_dump(), overrides)
        fs = FusionSettings.model_validate(data)
        assert fs.degraded.trigger in ("image", "path"), name

    # "path" is the library default, "image" the original Discussion C rule.
    def of(name):
        return FusionSettings.model_validate(
            apply_overrides(FusionSettings().model_dump(), ds.TRIGGERS[name])
        )

    assert of("path").degraded == FusionSettings().degraded
    img = of("image").degraded
    assert (img.trigger, img.on_ratio, img.off_ratio, img.release_frames) == ("image", 0.5, 0.35, 0)


def test_specs_match_the_degraded_table_and_table_v():
    specs = ds.study_specs(ds.TRIGGERS["path"], n=2, l0_n=1)
    assert [(s.scene, s.scene_seed, s.slowdown) for s in specs["off"]] == [
        (sc, j, False) for sc in ("mirror", "wet_floor", "glass_facade") for j in (0, 1)
    ]
    assert all(s.slowdown and s.fusion_overrides == ds.TRIGGERS["path"] for s in specs["on"])
    assert [(s.glare, s.scene, s.scene_seed) for s in specs["l0"]] == [
        ("L0", "corridor", 0),
        ("L0", "glass", 0),
        ("L0", "window", 0),
    ]
    # The policy-off trials are the full profile's degraded-mode trials (same key, same task).
    plan = build_plan(get_profile("full", trials_degraded=2), None)
    assert [s.key for s in specs["off"] if s.scene == "mirror"] == [
        s.key for s in plan.degraded[("mirror", False)]
    ]


def test_summary_and_result_by_hand():
    specs = ds.study_specs(ds.TRIGGERS["path"], n=2, l0_n=1, scenes=("mirror",))
    off0, off1 = specs["off"]
    on0, on1 = specs["on"]
    records = {
        off0.key: _rec(off0, "success", 20.0),
        off1.key: _rec(off1, "collision", 10.0),
        on0.key: _rec(on0, "success", 30.0, deg=6.0),
        on1.key: _rec(on1, "timeout", 50.0, deg=10.0, low_ratio_mean=float("nan")),
    }
    for s in specs["l0"]:
        records[s.key] = _rec(s, "success", 10.0)
    records = {k: ds.compact(v) for k, v in records.items()}
    assert "r_scores" not in records[off0.key]
    assert records[on1.key]["low_ratio_mean"] is None
    res = ds.build_result("path", ds.TRIGGERS["path"], specs, records, "cmd")
    off, on = res["table"]["mirror"]["off"], res["table"]["mirror"]["on"]
    assert (off["success"], off["collisions"], off["timeouts"], off["trials"]) == (50.0, 1, 0, 2)
    assert (on["success"], on["collisions"], on["timeouts"]) == (50.0, 0, 1)
    assert on["slowdown_share_pct"] == pytest.approx(100 * 16 / 80)
    assert on["trials_with_slowdown"] == 2 and on["time_to_goal_s"] == 30.0
    assert on["ratio_mean"] == pytest.approx(0.02)
    assert res["l0"]["all"]["slowdown_share_pct"] == 0.0 and res["l0"]["all"]["trials"] == 3
    assert res["missing_trials"] == 0 and len(res["trials"]) == 7
    json.dumps(res, allow_nan=False)  # plain JSON
    # A missing trial is counted, not invented.
    del records[on1.key]
    res = ds.build_result("path", ds.TRIGGERS["path"], specs, records, "cmd")
    assert res["missing_trials"] == 1 and res["table"]["mirror"]["on"]["trials"] == 1


def test_summary_of_nothing_and_of_errors():
    assert ds.summary([]) == {"trials": 0}
    assert ds.summary([{"key": "k", "error": "boom"}]) == {"trials": 0}
    assert math.isnan(float("nan"))


def test_command_line_rejects_bad_arguments(capsys):
    with pytest.raises(SystemExit):
        ds.main(["--scenes", "kitchen", "--parts", "off"])
    with pytest.raises(SystemExit):
        ds.main(["--parts", "maybe"])
    with pytest.raises(SystemExit):
        ds.main(["--n", "0"])
    with pytest.raises(SystemExit):
        ds.main(["--trigger", "nope"])


def test_command_line_aggregates_from_the_cache_without_running(tmp_path, capsys):
    specs = ds.study_specs(ds.TRIGGERS["image"], n=1, l0_n=0, scenes=("wet_floor",))
    cache = tmp_path / "records.jsonl"
    lines = [ds.compact(_rec(s)) for s in specs["off"] + specs["on"]]
    cache.write_text("\n".join(json.dumps(r) for r in lines) + "\n")
    out = tmp_path / "res.json"
    rc = ds.main(
        [
            "--trigger",
            "image",
            "--n",
            "1",
            "--l0-n",
            "0",
            "--scenes",
            "wet_floor",
            "--cache",
            str(cache),
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    res = json.loads(out.read_text())
    assert res["table"]["wet_floor"]["on"]["success"] == 100.0 and res["missing_trials"] == 0
    assert "wet_floor" in capsys.readouterr().out
