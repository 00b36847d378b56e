import json
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from glareguard.cli import sim_cmd
from glareguard.errors import InputError, RecordingError
from glareguard.recording import read_recording
from glareguard.sim.corpus import plan_corpus
from glareguard.sim.corruption import GLARE_LEVELS
from glareguard.sim.scenes import SCENES


def _app() -> typer.Typer:
    app = typer.Typer()
    bench = typer.Typer()
    app.add_typer(bench, name="bench")
    sim_cmd.register(app, bench)
    return app


SMALL = ["--width", "106", "--height", "60"]


def test_sim_writes_a_readable_recording(tmp_path: Path) -> None:
    out = tmp_path / "rec"
    res = CliRunner().invoke(
        _app(),
        [
            "sim",
            "--scene",
            "glass",
            "--glare",
            "L2",
            "--frames",
            "3",
            "--seed",
            "2",
            "--out",
            str(out),
            *SMALL,
        ],
    )
    assert res.exit_code == 0, res.output
    rec = read_recording(out)
    assert len(rec) == 3 and rec.has_poses and rec.has_depth_gt
    assert rec.reference_map is not None and rec.reference_map.occupied.any()
    assert rec.info["scene"] == "glass" and rec.info["glare"] == "L2"
    f = rec.frame(2)
    assert f.rgb is not None and f.rgb.shape == (60, 106, 3)


@pytest.mark.parametrize(
    ("args", "error", "message"),
    [
        (["--scene", "kitchen"], InputError, "unknown scene 'kitchen'"),
        (["--glare", "L7"], InputError, "unknown glare level 'L7'"),
        (["--frames", "-1"], InputError, "--frames must be >= 1"),
        ([], InputError, "--out DIR is required"),
    ],
)
def test_sim_bad_arguments(tmp_path: Path, args: list[str], error: type, message: str) -> None:
    out = ["--out", str(tmp_path / "x")] if args else []
    res = CliRunner().invoke(_app(), ["sim", *args, *out, *SMALL])
    assert isinstance(res.exception, error)
    assert message in str(res.exception)
    assert not (tmp_path / "x").exists()


def test_sim_unwritable_output(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    res = CliRunner().invoke(_app(), ["sim", "--frames", "1", "--out", str(blocker / "rec"), *SMALL])
    assert isinstance(res.exception, RecordingError)
    assert str(blocker / "rec") in str(res.exception)


def test_sim_stats_prints_targets(tmp_path: Path) -> None:
    js = tmp_path / "stats.json"
    res = CliRunner().invoke(
        _app(),
        ["sim", "stats", "--scene", "corridor", "--glare", "L1", "--frames", "2", "--json", str(js), *SMALL],
    )
    assert res.exit_code == 0, res.output
    assert "18.5" in res.output and "0.185" in res.output  # the Table III targets
    assert "max(0.05 m, 0.05 D*)" in res.output  # the definitions are printed
    rows = json.loads(js.read_text())["rows"]
    assert rows[0]["scene"] == "corridor" and 0.0 <= rows[0]["hole_rate"] <= 1.0
    bad = CliRunner().invoke(_app(), ["sim", "stats", "--scene", "attic", *SMALL])
    assert isinstance(bad.exception, InputError)


def test_corpus_plan_splits_cover_everything() -> None:
    for n in (9, 10, 20, 52):
        entries = plan_corpus(n, seed=3)
        assert len(entries) == n and len({e.name for e in entries}) == n
        for split in ("train", "val", "test"):
            part = [e for e in entries if e.split == split]
            assert {e.scene for e in part} == set(SCENES), (n, split)
            assert {e.glare for e in part} == set(GLARE_LEVELS), (n, split)
        n_train = sum(e.split == "train" for e in entries)
        if n >= 20:  # with 9 sequences the minimum of 3 per split rules
            assert n_train >= 0.6 * n
    with pytest.raises(InputError):
        plan_corpus(8)


def test_corpus_command(tmp_path: Path) -> None:
    out = tmp_path / "corpus"
    res = CliRunner().invoke(
        _app(),
        [
            "sim",
            "corpus",
            "--out",
            str(out),
            "--sequences",
            "9",
            "--frames",
            "1",
            "--seed",
            "1",
            "--width",
            "53",
            "--height",
            "30",
        ],
    )
    assert res.exit_code == 0, res.output
    splits = json.loads((out / "splits.json").read_text())
    names = splits["train"] + splits["val"] + splits["test"]
    assert len(names) == 9 and all(len(read_recording(out / n)) == 1 for n in names)
    again = CliRunner().invoke(
        _app(), ["sim", "corpus", "--out", str(out), "--sequences", "9", "--frames", "1"]
    )
    assert isinstance(again.exception, RecordingError)


def test_bench_sim_writes_json(tmp_path: Path) -> None:
    out = tmp_path / "bench.json"
    res = CliRunner().invoke(_app(), ["bench", "sim", "--frames", "1", "--out", str(out)])
    assert res.exit_code == 0, res.output
    data = json.loads(out.read_text())
    assert [r["resolution"] for r in data["results"]] == ["848x480", "320x240"]
    for r in data["results"]:
        assert r["frames"] == 3  # one timed frame per scene
        assert r["fps"] > 0 and r["cpu_median_ms"] > 0
