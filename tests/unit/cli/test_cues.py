"""``glareguard model cues``: every local cue scored against the eval-real label, on a tiny synthetic
camera (JSON, table), bad datasets refused, and the shared real frames (skipped without ../shared)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from glareguard.errors import InputError
from glareguard.training.cues import CUES, cue_scores
from tests.unit.cli.conftest import CliResult, assert_refused
from tests.unit.cli.test_eval_real import REAL, _dataset, first_real_frame, model  # noqa: F401 (fixture)

Cli = Callable[..., CliResult]
COMMITTED = Path(__file__).resolve().parents[3] / "docs" / "model" / "real" / "cues.json"


def test_cue_scores_have_the_frame_shape_and_follow_holes() -> None:
    depth = np.full((24, 32), 1.0, np.float32)
    depth[10:14, 10:14] = 0.0
    rgb = np.full((24, 32, 3), 80, np.uint8)
    rgb[0:4, 0:4] = 255
    got = cue_scores(depth, rgb)
    assert set(got) == set(CUES)
    for name, sc in got.items():
        assert sc.shape == depth.shape and sc.dtype == np.float64 and np.isfinite(sc).all(), name
    hd = got["hole_density_5"]
    assert hd[12, 9] > 0 and hd[22, 30] == 0  # next to the hole, far from it
    assert got["hole_nearness"][12, 9] > got["hole_nearness"][22, 30]
    assert got["saturation_21"][2, 2] > got["saturation_21"][20, 28]
    assert got["depth_std_5"][22, 30] == 0  # flat valid depth


@pytest.mark.parametrize(
    ("depth", "rgb"),
    [
        (np.zeros((8, 8), np.float64), np.zeros((8, 8, 3), np.uint8)),  # depth dtype
        (np.zeros((8,), np.float32), np.zeros((8, 3), np.uint8)),  # not an image
        (np.zeros((8, 8), np.float32), np.zeros((8, 9, 3), np.uint8)),  # rgb shape
        (np.zeros((8, 8), np.float32), np.zeros((8, 8, 3), np.float32)),  # rgb dtype
    ],
)
def test_cue_scores_refuse_bad_shapes(depth: np.ndarray, rgb: np.ndarray) -> None:
    with pytest.raises(InputError):
        cue_scores(depth, rgb)


def test_cues_writes_pooled_and_per_frame_auprc(cli: Cli, tmp_path: Path, model: Path) -> None:  # noqa: F811
    ds = _dataset(tmp_path / "cam")
    code, out, err = cli("model", "cues", ds, "--model", model, "--out", tmp_path / "cues.json")
    assert code == 0, err
    assert "hole_density_81" in out and "transparent_mask" in out
    res = json.loads((tmp_path / "cues.json").read_text())
    overall = res["overall"]
    # the synthetic frames: 64 of 2 x 504 valid pixels are 4 cm off, and the mask marks exactly them
    assert overall["pixels_valid"] == 2 * 504 and overall["base_rate"] == pytest.approx(64 / 1008)
    assert overall["auprc"]["transparent_mask"] == 1.0
    assert set(overall["auprc"]) == {*CUES, "model", "heuristic", "transparent_mask"}
    assert [f["frame"] for f in res["frames"]] == ["000000.png", "000001.png"]


def test_cues_refuses_bad_datasets(cli: Cli, tmp_path: Path, model: Path) -> None:  # noqa: F811
    assert_refused(cli("model", "cues", tmp_path / "nope", "--model", model), "does not exist")
    (tmp_path / "taken").mkdir()
    res = cli("model", "cues", _dataset(tmp_path / "cam", 1), "--model", model, "--out", tmp_path / "taken")
    assert_refused(res, "taken")


@pytest.mark.skipif(not REAL.exists(), reason="../shared/data/real is not here")
def test_committed_cue_study_is_what_the_command_writes_on_the_real_frames(cli: Cli, tmp_path: Path) -> None:
    code, _, err = cli("model", "cues", first_real_frame(tmp_path / "one"), "--out", tmp_path / "cues.json")
    assert code == 0, err
    (got,) = json.loads((tmp_path / "cues.json").read_text())["frames"]
    res = json.loads(COMMITTED.read_text())
    committed = res["frames"][0]
    assert got["frame"] == committed["frame"] == "000000.png"
    assert got["auprc"].keys() == committed["auprc"].keys()
    for name, value in committed["auprc"].items():
        assert got["auprc"][name] == pytest.approx(value, abs=1e-6), name
    pooled = res["overall"]["auprc"]
    # what docs/model.md concludes from it: no local cue comes near the goal of 0.30
    assert max(v for k, v in pooled.items() if k in CUES) < 0.30 < pooled["transparent_mask"]
