"""Resuming from a records file: a record is reused only for the model bytes it ran on.

A trial key names the model by path, so a model replaced at the same path would otherwise be scored
with the old model's records, silently."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from glareguard.evaluation import runner
from glareguard.evaluation.jobs import ORACLE_MODEL, TrialSpec, model_file
from glareguard.evaluation.runner import model_shas, run_specs, stale_records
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
    done = {s.key: {"key": s.key, "model_sha256": file_sha256(model)} for s in (specs["drm"], specs["rate"])}
    done[specs["rate"].key]["model_sha256"] = "f" * 64
    # a deadline in the past runs nothing: what comes back is what was reused
    out = run_specs([specs["drm"], specs["rate"]], 1, done, deadline_unix_s=0.0)
    assert set(out) == {specs["drm"].key}
    assert "1 earlier record(s) ran another model file" in capsys.readouterr().out


def test_a_new_record_names_the_model_bytes(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    model = make_model(tmp_path / "m.onnx", metadata={"input_height": 16, "input_width": 32})
    specs = _specs(model)
    monkeypatch.setattr(runner, "run_spec", lambda spec: {"key": spec.key, "FOR": 0.0})
    out = run_specs([specs["drm"], specs["baseline"]], 1)
    assert out[specs["drm"].key]["model_sha256"] == file_sha256(model)
    assert "model_sha256" not in out[specs["baseline"].key]
