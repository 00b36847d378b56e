"""Fine-tuning on a user's own recordings: time split, ONNX -> DRMNet mapping, a tiny run, bad inputs."""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.torch
torch = pytest.importorskip("torch")

from glareguard.errors import ConfigError, ModelError, RecordingError  # noqa: E402
from glareguard.recording import RecordingFrame, write_recording  # noqa: E402
from glareguard.reference.multiview import MultiViewSettings  # noqa: E402
from glareguard.training.finetune import drmnet_from_onnx, load_init  # noqa: E402
from glareguard.training.finetune_plan import default_gap, min_part_frames, time_split  # noqa: E402
from glareguard.training.model import DRMNet, fold_for_inference  # noqa: E402
from tests.unit.cli.conftest import assert_refused  # noqa: E402
from tests.unit.training.synthetic import random_bn  # noqa: E402

from .synthetic import make_sequence  # noqa: E402

HW = (48, 64)  # the tiny models' input (the synthetic recordings are 64x48)
Cli = Callable[..., tuple[int, str, str]]


@pytest.fixture
def cli(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> Iterator[Cli]:
    """The real entry point in-process, as tests/unit/cli/conftest.py runs it."""
    from glareguard.cli.app import main

    def run(*args: str | Path) -> tuple[int, str, str]:
        monkeypatch.setattr(sys, "argv", ["glareguard", *map(str, args)])
        capsys.readouterr()
        with pytest.raises(SystemExit) as done:
            main()
        out = capsys.readouterr()
        code = done.value.code
        return (code if isinstance(code, int) else 1), out.out, out.err

    yield run


def _init_onnx(tmp_path: Path) -> Path:
    from glareguard.training.export import export_model

    torch.manual_seed(0)
    path = tmp_path / "init.onnx"
    export_model(random_bn(DRMNet(5)), path, tau_r=0.5, input_hw=HW)
    return path


def _recording(path: Path, frames: int = 40, poses: bool = True) -> Path:
    seq = make_sequence(path.name, frames=frames)
    out = [
        RecordingFrame(
            timestamp=i / 30.0,
            rgb=seq.rgb[i],
            depth_m=seq.depth_m[i],
            depth_gt_m=None if seq.depth_gt_m is None else seq.depth_gt_m[i],
            T_world_camera=seq.poses[i] if poses else None,
        )
        for i in range(frames)
    ]
    return write_recording(path, seq.intrinsics, out)


@pytest.mark.parametrize(
    ("frames", "fraction", "gap"), [(40, 0.25, 2), (300, 0.25, 16), (41, 0.3, 0), (100, 0.5, 7)]
)
def test_time_split_is_contiguous_disjoint_and_heldout_last(frames: int, fraction: float, gap: int) -> None:
    s = time_split(frames, fraction, gap)
    assert s.train.start == 0 and s.train.step == 1 and s.heldout.step == 1
    assert s.train.stop == s.gap.start and s.gap.stop == s.heldout.start and s.heldout.stop == frames
    assert len(s.gap) == gap and len(s.heldout) == int(np.ceil(fraction * frames))
    assert not set(s.train) & set(s.heldout)
    assert s.to_dict()["heldout"] == [s.heldout.start, frames]


def test_time_split_refuses_short_recordings_and_bad_fractions() -> None:
    with pytest.raises(RecordingError, match="leave 8 for training"):
        time_split(40, 0.25, 22, "rec")
    with pytest.raises(RecordingError, match="at least 9"):
        time_split(40, 0.2, 0)
    assert len(time_split(40, 0.2, 0, min_frames=8).heldout) == 8
    assert min_part_frames(MultiViewSettings()) == 9
    assert min_part_frames(MultiViewSettings(stride=2, min_support=4)) == 7
    with pytest.raises(ConfigError):
        time_split(100, 1.0, 0)
    assert default_gap(MultiViewSettings()) == 16


def test_onnx_weights_map_back_onto_drmnet(tmp_path: Path) -> None:
    path = _init_onnx(tmp_path)
    model = drmnet_from_onnx(path)
    torch.manual_seed(0)
    ref = random_bn(DRMNet(5))
    x = torch.rand(1, 5, *HW)
    with torch.no_grad():
        assert torch.max(torch.abs(model(x) - ref(x))) < 1e-5
        assert torch.max(torch.abs(fold_for_inference(model)(x) - ref(x))) < 1e-5
    init = load_init(path)
    assert (
        init.kind == "onnx"
        and init.meta.tau_r == 0.5
        and (init.meta.input_height, init.meta.input_width) == HW
    )
    broken = tmp_path / "broken.onnx"
    broken.write_bytes(b"not an onnx file")
    with pytest.raises(ModelError, match="broken.onnx"):
        load_init(broken)
    with pytest.raises(ConfigError, match=r"\.onnx model or a \.pt"):
        load_init(tmp_path / "init.json")


def test_tiny_finetune_from_onnx_and_from_its_checkpoint(tmp_path: Path, cli: Cli) -> None:
    from glareguard.services.reliability.estimator import ReliabilityEstimator

    t0 = time.perf_counter()
    init = _init_onnx(tmp_path)
    rec = _recording(tmp_path / "rec")
    report = tmp_path / "docs" / "finetune.json"
    args = [
        "--set",
        "batch_size=2",
        "--crop",
        "32x48",
        "--epochs",
        "1",
        "--steps-per-epoch",
        "2",
        "--threads",
        "1",
    ]
    code, out, err = cli(
        "train", "--init", init, rec, "--out", tmp_path / "run", "--gap", "2", "--report", report, *args
    )
    assert code == 0, out + err
    rep = json.loads(report.read_text())
    assert rep == json.loads((tmp_path / "run" / "finetune.json").read_text())
    split = rep["recordings"][0]
    assert (split["train"], split["gap"], split["heldout"]) == ([0, 28], [28, 30], [30, 40])
    assert rep["train_frames"] == 28 and rep["heldout_frames"] == 10
    held = rep["heldout"]
    for when in ("before", "after"):
        for kind in ("reference", "reference_valid", "true_depth", "true_depth_valid"):
            sc = held[when][kind]
            assert 0.0 <= sc["auprc"] <= 1.0 and 0.0 <= sc["ece"] <= 1.0 and sc["pixels"] > 0, (when, kind)
    assert held["before"]["reference"]["pixels"] == held["after"]["reference"]["pixels"]
    assert held["before"]["reference"]["tau_r"] == 0.5
    est = ReliabilityEstimator(tmp_path / "run" / "drm_net.onnx", threads=1)
    est.setup()
    r = est.predict(np.zeros((48, 64, 3), np.uint8), np.full((48, 64), 2.0, np.float32), None)
    assert r.shape == (48, 64) and 0.0 <= float(r.min()) <= float(r.max()) <= 1.0
    assert est.model_id == "drm_net-ft" and est.tau_r == rep["model"]["tau_r"]
    assert "heldout_true_depth_auprc_after" in est.metadata.metrics
    # the checkpoint it wrote is an init too (BN statistics kept, scored through an export of itself)
    code, out, err = cli(
        "train",
        "--init",
        tmp_path / "run" / "finetuned.pt",
        rec,
        "--out",
        tmp_path / "run2",
        "--gap",
        "2",
        *args,
    )
    assert code == 0, out + err
    rep2 = json.loads((tmp_path / "run2" / "finetune.json").read_text())
    assert rep2["init"]["kind"] == "checkpoint" and (tmp_path / "run2" / "init.onnx").exists()
    # the init's export scores as the first run's fine-tuned model did on the same frames
    assert rep2["heldout"]["before"]["reference"]["auprc"] == pytest.approx(
        held["after"]["reference"]["auprc"], abs=1e-4
    )
    assert time.perf_counter() - t0 < 20.0


def test_bad_inputs_are_refused_in_one_line(tmp_path: Path, cli: Cli) -> None:
    init = _init_onnx(tmp_path)
    rec = _recording(tmp_path / "rec")
    no_poses = _recording(tmp_path / "no_poses", poses=False)
    short = _recording(tmp_path / "short", frames=20)
    out = tmp_path / "run"
    assert_refused(cli("train", "--init", init, no_poses, "--out", out), no_poses, "no poses")
    assert_refused(
        cli("train", "--init", init, tmp_path / "missing", "--out", out),
        tmp_path / "missing",
        "does not exist",
    )
    assert_refused(
        cli("train", "--init", tmp_path / "nope.onnx", rec, "--out", out), "nope.onnx", "does not exist"
    )
    assert_refused(cli("train", "--init", init, short, "--out", out), short, "20 frames")
    assert_refused(cli("train", "--init", init, rec, "--channels", "4", "--out", out), "--channels")
    assert_refused(cli("train", "--init", init, rec, "--heldout", "1.5", "--out", out), "heldout_fraction")
    assert_refused(cli("train", rec, "--heldout", "0.2", "--out", out), "--heldout", "--init")
    assert_refused(cli("train", rec, short, "--out", out), "one corpus folder")
    (rec / "depth" / sorted((rec / "depth").iterdir())[3].name).unlink()
    assert_refused(cli("train", "--init", init, rec, "--out", out), "is missing")
    assert not (out / "drm_net.onnx").exists()


def test_table_top_recordings_are_labelled_by_clean_depth(tmp_path: Path) -> None:
    """``truth_scenes`` picks the reference per recording from its info.yaml; the rest keep theirs."""
    from glareguard.recording import write_recording
    from glareguard.recording.tum import RecordingFrame
    from glareguard.training.train import TrainSettings, prepare_cache, selection_names, sequence_reference

    seq = make_sequence("s", frames=4)
    frames = [
        RecordingFrame(i / 30.0, seq.rgb[i], seq.depth_m[i], seq.depth_m[i] * 0.99, seq.poses[i])
        for i in range(4)
    ]
    for name, scene in (("table", "tabletop"), ("hall", "corridor")):
        write_recording(tmp_path / name, seq.intrinsics, frames, info={"scene": scene})
    st = TrainSettings(corpus=tmp_path, input_hw=(48, 64))
    assert sequence_reference(tmp_path / "table", st) == "truth"
    assert sequence_reference(tmp_path / "hall", st) == "multiview"
    assert sequence_reference(tmp_path / "table", st.model_copy(update={"truth_scenes": ()})) == "multiview"
    table, hall = prepare_cache(tmp_path, ["table", "hall"], st)
    assert table.meta["reference"] == "truth" and hall.meta["reference"] == "multiview"
    # tau_R and the best checkpoint are picked on the navigation recordings when there are any
    assert selection_names(st, ["table", "hall"]) == ["hall"]
    assert selection_names(st, ["table"]) == ["table"]
