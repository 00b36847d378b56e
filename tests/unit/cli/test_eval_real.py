"""``glareguard model eval-real``: a tiny synthetic camera check end to end (tables, JSON, pictures),
one-line refusals of bad datasets and --out, and one real D435 frame (skipped without ../shared)."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from tests.unit.cli.conftest import CliResult, assert_refused
from tests.unit.reliability.conftest import make_model

Cli = Callable[..., CliResult]
ROOT = Path(__file__).resolve().parents[3]
REAL = ROOT.parent / "shared" / "data" / "real" / "cleargrasp-d435"
COMMITTED = ROOT / "docs" / "model" / "real" / "eval_real.json"


def _dataset(path: Path, frames: int = 2) -> Path:
    """16x32 frames at 0.8 m: a 4x8 patch 4 cm off (wrong while valid) and a 2x4 hole."""
    for sub in ("rgb", "depth", "depth_ref", "mask"):
        (path / sub).mkdir(parents=True)
    lines = {"rgb": [], "depth": []}
    for i in range(frames):
        ref = np.full((16, 32), 800, dtype=np.uint16)
        raw = ref.copy()
        raw[4:8, 4:12] += 40
        raw[12:14, 20:24] = 0
        mask = np.zeros((16, 32), dtype=np.uint8)
        mask[4:8, 4:12] = 255
        name = f"{i:06d}.png"
        Image.fromarray(raw).save(path / "depth" / name)
        Image.fromarray(ref).save(path / "depth_ref" / name)
        Image.fromarray(mask).save(path / "mask" / name)
        Image.fromarray(np.full((16, 32, 3), 90, np.uint8)).save(path / "rgb" / name)
        for k in lines:
            lines[k].append(f"{i}.0 {k}/{name}")
    for k, v in lines.items():
        (path / f"{k}.txt").write_text("# timestamp filename\n" + "\n".join(v) + "\n", encoding="utf-8")
    (path / "camera.yaml").write_text("depth_scale: 1000.0\n", encoding="utf-8")
    return path


def first_real_frame(ds: Path) -> Path:
    """A one-frame dataset (symlinks) holding the shared real frame 000000."""
    for sub in ("rgb", "depth", "depth_ref", "mask"):
        (ds / sub).mkdir(parents=True)
        (ds / sub / "000000.png").symlink_to(REAL / sub / "000000.png")
    (ds / "camera.yaml").symlink_to(REAL / "camera.yaml")
    for k in ("rgb", "depth"):
        (ds / f"{k}.txt").write_text(f"0.0 {k}/000000.png\n")
    return ds


@pytest.fixture
def model(tmp_path: Path) -> Path:
    meta = {"model_id": "tiny", "in_channels": 5, "input_height": 16, "input_width": 32, "tau_r": 0.4}
    return make_model(tmp_path / "tiny.onnx", metadata=meta)


def test_eval_real_writes_json_and_pictures(cli: Cli, tmp_path: Path, model: Path) -> None:
    ds = _dataset(tmp_path / "cam")
    code, out, err = cli("model", "eval-real", ds, "--model", model, "--out", tmp_path / "res")
    assert code == 0, err
    for needle in ("AUPRC", "ECE", "missing", "000001.png", "all"):
        assert needle in out
    res = json.loads((tmp_path / "res" / "eval_real.json").read_text())
    overall = res["overall"]
    assert overall["counts"] == {"missing": 16, "correct": 2 * (512 - 32 - 8), "wrong": 64}
    assert overall["wrong_while_valid"] == 64 and overall["auprc_mask"] == 1.0
    assert overall["auprc_heuristic"] is not None and 0.0 <= overall["ece_model"] <= 1.0
    assert [f["picture"] for f in res["frames"]] == ["000000.png", "000001.png"]
    for name in ("000000.png", "000001.png", "reliability_diagram.png"):
        with Image.open(tmp_path / "res" / name) as im:
            assert im.size[0] > 100
    assert set(res["definitions"]) >= {"auprc", "heuristic", "ece", "counts"}


def test_eval_real_without_out_prints_only(cli: Cli, tmp_path: Path, model: Path) -> None:
    code, out, err = cli("model", "eval-real", _dataset(tmp_path / "cam", 1), "--model", model)
    assert code == 0, err
    assert "000000.png" in out and not list(tmp_path.glob("**/eval_real.json"))


def test_eval_real_refuses_bad_datasets(cli: Cli, tmp_path: Path, model: Path) -> None:
    assert_refused(cli("model", "eval-real", tmp_path / "nope", "--model", model), "does not exist")
    (tmp_path / "file").write_text("x")
    assert_refused(cli("model", "eval-real", tmp_path / "file", "--model", model), "is not a folder")
    ds = _dataset(tmp_path / "cam")
    shutil.rmtree(ds / "depth_ref")
    assert_refused(cli("model", "eval-real", ds, "--model", model), "lacks depth_ref")
    ds = _dataset(tmp_path / "cam2")
    (ds / "rgb.txt").write_text("0.0 rgb/000000.png\n")
    assert_refused(cli("model", "eval-real", ds, "--model", model), "depth.txt lists 2 frames but rgb.txt 1")
    ds = _dataset(tmp_path / "cam3")
    Image.fromarray(np.zeros((8, 8), np.uint16)).save(ds / "depth_ref" / "000001.png")
    assert_refused(cli("model", "eval-real", ds, "--model", model), "depth_ref/000001.png has shape (8, 8)")
    ds = _dataset(tmp_path / "cam4")
    Image.fromarray(np.zeros((16, 32), np.uint8)).save(ds / "depth" / "000000.png")  # 8-bit depth
    assert_refused(cli("model", "eval-real", ds, "--model", model), "000000.png")


def test_eval_real_refuses_an_out_that_is_a_file(cli: Cli, tmp_path: Path, model: Path) -> None:
    (tmp_path / "taken").write_text("x")
    res = cli(
        "model", "eval-real", _dataset(tmp_path / "cam", 1), "--model", model, "--out", tmp_path / "taken"
    )
    assert_refused(res, "is not a folder")


@pytest.mark.skipif(not REAL.exists(), reason="../shared/data/real is not here")
def test_eval_real_on_a_real_frame_matches_the_committed_figures(cli: Cli, tmp_path: Path) -> None:
    """Frame 000000 alone, through the shipped model: the numbers docs/model/real/ quotes."""
    code, _, err = cli("model", "eval-real", first_real_frame(tmp_path / "one"), "--out", tmp_path / "res")
    assert code == 0, err
    (got,) = json.loads((tmp_path / "res" / "eval_real.json").read_text())["frames"]
    committed = json.loads(COMMITTED.read_text())["frames"][0]
    assert committed["frame"] == got["frame"] == "000000.png"
    for key in ("auprc_model", "auprc_heuristic", "ece_model", "base_rate"):
        assert got[key] == pytest.approx(committed[key], abs=1e-6), key
    assert got["counts"] == committed["counts"]


def test_eval_real_out_without_the_plots_extra_is_refused_first(
    cli: Cli, tmp_path: Path, model: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import glareguard.extras

    monkeypatch.setattr(glareguard.extras, "missing", lambda *m: list(m))
    res = cli(
        "model", "eval-real", _dataset(tmp_path / "cam", 1), "--model", model, "--out", tmp_path / "res"
    )
    assert_refused(res, "glareguard[plots]")
    assert not (tmp_path / "res").exists()
