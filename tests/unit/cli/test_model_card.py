"""``glareguard model card``: the card's figures are written by the command that measures them (val and
test through model eval, real through eval-real), into its JSON and, on request, the model's JSON."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from glareguard.camera import Intrinsics
from glareguard.recording import write_recording
from glareguard.recording.tum import RecordingFrame
from glareguard.training.card import card_metrics, split_by_scene
from tests.unit.cli.conftest import CliResult, assert_refused
from tests.unit.cli.test_eval_real import _dataset
from tests.unit.reliability.conftest import make_model

Cli = Callable[..., CliResult]


def _corpus(path: Path) -> Path:
    k = Intrinsics(width=32, height=16, fx=20.0, fy=20.0, cx=15.5, cy=7.5)
    gt = np.full((16, 32), 2.0, dtype=np.float32)
    for name in ("a", "b"):
        frames = []
        for i in range(2):
            d = gt.copy()
            d[:4] = 0.0  # holes
            d[4:6] = 3.0  # spikes
            frames.append(RecordingFrame(i / 30, None, d, gt, np.eye(4)))
        write_recording(path / name, k, frames)
    (path / "splits.json").write_text(json.dumps({"train": ["x"], "val": ["a"], "test": ["b"]}))
    return path


def test_card_writes_every_figure_with_its_command(cli: Cli, tmp_path: Path) -> None:
    meta = {"model_id": "tiny", "in_channels": 5, "input_height": 16, "input_width": 32, "tau_r": 0.4}
    model = make_model(
        tmp_path / "tiny.onnx", metadata={**meta, "metrics": {"test_auprc": 0.931}, "opset": 17}
    )
    corpus, real, out = _corpus(tmp_path / "corpus"), _dataset(tmp_path / "real"), tmp_path / "card.json"
    code, _, err = cli(
        "model", "card", corpus, "--real", real, "--model", model, "--out", out, "--update-model"
    )
    assert code == 0, err
    card = json.loads(out.read_text())
    m = card["metrics"]
    assert m["test_auprc"] == card["test"]["auprc"] != 0.931  # the typed figure is gone
    # every 4th row: 0 (hole), 4 (spike), 8 and 12 (clean)
    assert m["test_base_rate"] == 0.5 and m["val_base_rate"] == 0.5
    assert m["real_counts"] == card["real"]["overall"]["counts"]
    assert m["real_auprc_oracle_mask"] == 1.0
    assert m["written_by"].startswith(f"glareguard model card {corpus} --real {real}")
    assert set(card["seconds"]) == {"eval_val", "eval_test", "eval_real"}
    written = json.loads(model.with_suffix(".json").read_text())
    assert written["metrics"] == m and written["opset"] == 17 and written["tau_r"] == 0.4


def test_card_without_splits_names_the_regenerating_command(cli: Cli, tmp_path: Path) -> None:
    model = make_model(tmp_path / "tiny.onnx", metadata={"input_height": 16, "input_width": 32})
    res = cli("model", "card", tmp_path / "none", "--model", model, "--out", tmp_path / "c.json")
    assert_refused(res, "no splits.json", "--make-corpus", "sim_corpus")


SIM = {"auprc": 0.9, "f1_at_tau_r": 0.8, "best_f1": 0.85, "base_rate": 0.3, "pixels": 10, "definition": "d"}


def test_card_metrics_without_real_frames() -> None:
    sim = dict(SIM)
    m = card_metrics(sim, {**sim, "auprc": 0.7}, None, "cmd")
    assert m["val_auprc"] == 0.9 and m["test_auprc"] == 0.7 and m["written_by"] == "cmd"
    assert not any(k.startswith("real_") for k in m)
    with pytest.raises(KeyError):
        card_metrics({"auprc": 0.9}, sim, None, "cmd")


def test_table_top_sequences_are_scored_apart_from_the_navigation_ones() -> None:
    names = ["corridor_L0_s3", "tabletop_L0_s3_0", "glass_L2_s3", "tabletop_L1_s3_1"]
    scene_of = {"corridor_L0_s3": "corridor", "glass_L2_s3": "glass"}
    scene_of |= {n: "tabletop" for n in names if n.startswith("tabletop")}
    assert split_by_scene(names, scene_of) == (
        ["corridor_L0_s3", "glass_L2_s3"],
        ["tabletop_L0_s3_0", "tabletop_L1_s3_1"],
    )
    sim = dict(SIM)
    m = card_metrics(sim, sim, None, "cmd", {"test": {**sim, "auprc": 0.4}})
    assert m["test_auprc"] == 0.9 and m["test_tabletop_auprc"] == 0.4
    assert "val_tabletop_auprc" not in m


def test_the_shipped_card_figures_are_the_commands_output() -> None:
    """drm_net.json's metrics are the ones ``model card`` wrote to docs/model/card.json, and its real
    figures those ``eval-real`` wrote to docs/model/real/ (no figure typed into one file alone)."""
    root = Path(__file__).resolve().parents[3]
    shipped = json.loads((root / "glareguard" / "models" / "drm_net.json").read_text())["metrics"]
    card = json.loads((root / "docs" / "model" / "card.json").read_text())
    real = json.loads((root / "docs" / "model" / "real" / "eval_real.json").read_text())["overall"]
    assert shipped == card["metrics"]
    assert shipped["written_by"].startswith("glareguard model card ")
    assert shipped["real_auprc"] == pytest.approx(real["auprc_model"], abs=1e-9)
    assert shipped["real_auprc_heuristic"] == pytest.approx(real["auprc_heuristic"], abs=1e-9)
    assert shipped["real_counts"] == real["counts"]


def test_resize_picks_tau_r_on_the_navigation_val_sequences(cli: Cli, tmp_path: Path) -> None:
    """``model resize --tau-from`` re-picks tau_R as training does: table-top sequences (labelled by
    clean depth in training) do not pick the threshold fusion applies to navigation frames."""
    corpus = _corpus(tmp_path / "corpus")
    (corpus / "a" / "info.yaml").write_text("scene: corridor\nglare: L1\n", encoding="utf-8")
    _corpus(tmp_path / "more")
    (tmp_path / "more" / "a").rename(corpus / "t")
    (corpus / "t" / "info.yaml").write_text("scene: tabletop\nglare: L0\n", encoding="utf-8")
    (corpus / "splits.json").write_text(json.dumps({"train": ["x"], "val": ["a", "t"], "test": ["b"]}))
    model = make_model(tmp_path / "tiny.onnx", metadata={"input_height": 16, "input_width": 32})
    out = tmp_path / "small.onnx"
    code, text, err = cli("model", "resize", model, "--out", out, "--input", "16x16", "--tau-from", corpus)
    assert code == 0, err
    assert "on 1 val sequences" in " ".join(text.split())
    meta = json.loads(out.with_suffix(".json").read_text())
    assert 0.0 <= meta["tau_r"] <= 1.0
