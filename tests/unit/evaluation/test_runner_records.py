"""Resuming from a records file: a record is reused only for the model bytes and settings it ran with.

A trial key names the model by path and holds the overrides, not the defaults they apply to, so a
model replaced at the same path, or a changed library default, would otherwise be scored with the old
records, silently."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from glareguard.evaluation import degraded_study, jobs, runner
from glareguard.evaluation.jobs import ORACLE_MODEL, TrialSpec, model_file, settings_sha256, trigger_settings
from glareguard.evaluation.runner import (
    model_shas,
    run_specs,
    settings_shas,
    stale_records,
    stale_settings,
    stale_trigger,
)
from glareguard.services.fusion.settings import FusionSettings
from glareguard.services.reliability.model_file import DEFAULT_MODEL_PATH, file_sha256
from tests.unit.reliability.conftest import make_model


def _specs(model: Path) -> dict[str, TrialSpec]:
    return {
        "drm": TrialSpec("L2", "drm_rgf", "glass", 0, model=str(model)),
        "rate": TrialSpec("L2", "drm_rgf:rate", "glass", 1, model=str(model)),
        "oracle": TrialSpec("L2", "drm_rgf", "glass", 2, model=ORACLE_MODEL),
        "baseline": TrialSpec("L2", "validity_gating", "glass", 0, model=str(model)),
    }


def test_model_file_is_the_onnx_file_a_trial_runs(tmp_path: Path) -> None:
    specs = _specs(tmp_path / "m.onnx")
    assert model_file(specs["drm"]) == model_file(specs["rate"]) == tmp_path / "m.onnx"
    assert model_file(specs["oracle"]) is None and model_file(specs["baseline"]) is None
    assert model_file(TrialSpec("L2", "drm_rgf", "glass", 0)) == DEFAULT_MODEL_PATH


def test_records_of_other_model_bytes_are_stale(tmp_path: Path) -> None:
    model = make_model(tmp_path / "m.onnx", metadata={"input_height": 16, "input_width": 32})
    specs = _specs(model)
    sha = file_sha256(model)
    done: dict[str, dict[str, Any]] = {
        specs["drm"].key: {"key": specs["drm"].key, "model_sha256": sha},
        specs["rate"].key: {"key": specs["rate"].key, "model_sha256": "0" * 64},  # replaced since
        specs["oracle"].key: {"key": specs["oracle"].key},  # runs no file
        specs["baseline"].key: {"key": specs["baseline"].key},  # runs no file
    }
    assert stale_records(model_shas(specs.values()), done) == [specs["rate"].key]
    del done[specs["drm"].key]["model_sha256"]  # a record from before the field: not known to match
    assert stale_records(model_shas(specs.values()), done) == [specs["drm"].key, specs["rate"].key]
    (tmp_path / "m.onnx").unlink()
    assert set(stale_records(model_shas(specs.values()), done)) == {specs["drm"].key, specs["rate"].key}


def test_run_specs_runs_stale_records_again(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    model = make_model(tmp_path / "m.onnx", metadata={"input_height": 16, "input_width": 32})
    specs = _specs(model)
    done = {
        s.key: {"key": s.key, "model_sha256": file_sha256(model), "settings_sha256": settings_sha256(s)}
        for s in (specs["drm"], specs["rate"], specs["oracle"], specs["baseline"])
    }
    done[specs["rate"].key]["model_sha256"] = "f" * 64
    done[specs["oracle"].key]["settings_sha256"] = "e" * 64
    del done[specs["baseline"].key]["settings_sha256"]  # a record from before the field
    # a deadline in the past runs nothing: what comes back is what was reused
    out = run_specs(specs.values(), 1, done, deadline_unix_s=0.0)
    assert set(out) == {specs["drm"].key}
    assert "3 earlier record(s) ran another model file or other settings" in capsys.readouterr().out


def test_a_new_record_names_the_model_bytes(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    model = make_model(tmp_path / "m.onnx", metadata={"input_height": 16, "input_width": 32})
    specs = _specs(model)
    monkeypatch.setattr(runner, "run_spec", lambda spec: {"key": spec.key, "FOR": 0.0})
    out = run_specs([specs["drm"], specs["baseline"]], 1)
    assert out[specs["drm"].key]["model_sha256"] == file_sha256(model)
    assert "model_sha256" not in out[specs["baseline"].key]
    for name in ("drm", "baseline"):
        assert out[specs[name].key]["settings_sha256"] == settings_sha256(specs[name])


def _with_default(monkeypatch: pytest.MonkeyPatch, section: str, field: str, value: float) -> None:
    """Stand in for a changed library default: every trial's settings get ``value``."""
    resolve = jobs.fusion_settings_for

    def changed(spec: TrialSpec, nav: Any) -> FusionSettings:
        fs = resolve(spec, nav)
        part = getattr(fs, section).model_copy(update={field: value})
        return fs.model_copy(update={section: part})

    monkeypatch.setattr(jobs, "fusion_settings_for", changed)


def test_a_changed_default_makes_the_records_it_affects_stale(monkeypatch: pytest.MonkeyPatch) -> None:
    off = TrialSpec("L2", "drm_rgf", "mirror", 0)
    on = TrialSpec("L2", "drm_rgf", "mirror", 0, slowdown=True)
    before = settings_shas([off, on])
    done = {k: {"key": k, "settings_sha256": sha} for k, sha in before.items()}
    assert stale_settings(before, done) == []
    # the trigger threshold steers only trials with the slow-down policy on
    _with_default(monkeypatch, "degraded", "on_ratio", 0.2)
    assert stale_settings(settings_shas([off, on]), done) == [on.key]
    # a fusion default every trial uses makes every record stale
    _with_default(monkeypatch, "rgf", "lambda_", 0.5)
    assert stale_settings(settings_shas([off, on]), done) == [off.key, on.key]


def test_the_degraded_study_cache_keeps_what_a_resume_checks() -> None:
    spec = TrialSpec("L2", "drm_rgf", "mirror", 0, slowdown=True)
    rec = {"key": spec.key, "outcome": "success", "model_sha256": "a" * 64, "samples": [1, 2]}
    rec["settings_sha256"] = settings_sha256(spec)
    kept = degraded_study.compact(rec)
    assert kept["model_sha256"] == "a" * 64 and kept["settings_sha256"] == rec["settings_sha256"]
    assert "samples" not in kept


def test_trials_whose_trigger_time_is_reported_rerun_for_another_trigger(
    capsys: pytest.CaptureFixture[str],
) -> None:
    # A policy-off record stays valid under a re-calibrated trigger, except where a table reports its
    # trigger time (the L0 check): there it must have measured the trigger it resolves to now.
    l0 = TrialSpec("L0", "validity_gating", "corridor", 0)
    other = TrialSpec("L0", "validity_gating", "corridor", 1)
    old = {**trigger_settings(l0), "on_ratio": 0.1, "off_ratio": 0.07}
    done = {
        s.key: {"key": s.key, "settings_sha256": settings_sha256(s), "trigger_settings": old}
        for s in (l0, other)
    }
    assert stale_trigger([l0, other], frozenset({l0.key}), done) == [l0.key]
    done[l0.key]["trigger_settings"] = trigger_settings(l0)
    assert stale_trigger([l0, other], frozenset({l0.key}), done) == []
    done[l0.key]["trigger_settings"] = old
    out = run_specs([l0, other], 1, done, deadline_unix_s=0.0, trigger_keys=frozenset({l0.key}))
    assert set(out) == {other.key}
    assert "1 earlier record(s)" in capsys.readouterr().out


def test_the_plan_names_the_trials_of_the_l0_trigger_check() -> None:
    from glareguard.evaluation.plan import build_plan
    from glareguard.evaluation.profiles import get_profile

    plan = build_plan(get_profile("tiny"), None)
    checked = plan.trigger_check_specs()
    assert set(checked) == {"drm_rgf", "drm_rgf:rate"}
    assert all(s.glare == "L0" and not s.slowdown for specs in checked.values() for s in specs)


def test_run_logged_hands_on_only_the_records_it_ran(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # what the report's "this call ran N trials" counts: new records, not the ones reused from the log
    monkeypatch.setattr(runner, "run_spec", lambda spec: {"key": spec.key, "FOR": 0.0})
    a = TrialSpec("L0", "validity_gating", "corridor", 0)
    b = TrialSpec("L0", "validity_gating", "corridor", 1)
    log = tmp_path / "records.jsonl"
    first: list[str] = []
    runner.run_logged([a], 1, log, "t", on_record=lambda rec: first.append(rec["key"]))
    again: list[str] = []
    out = runner.run_logged([a, b], 1, log, "t", on_record=lambda rec: again.append(rec["key"]))
    assert first == [a.key] and again == [b.key] and set(out) == {a.key, b.key}
    assert len(log.read_text().splitlines()) == 2
