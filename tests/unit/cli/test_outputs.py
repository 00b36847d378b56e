"""JSON-writing and model commands: an --out that cannot be written, and zero/negative counts, are
refused in one line with exit code 2 before any long work starts."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import pytest

from tests.unit.cli.conftest import CliResult, assert_refused

Cli = Callable[..., CliResult]

# Commands whose --out is a JSON (or ONNX) file; each would run for seconds to minutes before writing.
FILE_OUT_COMMANDS = [
    ["bench", "sim", "--frames", "1"],
    ["bench", "fusion", "--frames", "2", "--octomap-frames", "1"],
    ["bench", "fusion-stride", "--frames", "2"],
    ["bench", "reliability-stride", "--frames", "2"],
    ["bench", "reliability", "--runs", "1"],
    ["reference-stress", "--artifacts", "1"],
    ["export", "{tmp}/missing.pt"],
]


def _args(cmd: list[str], tmp: Path) -> list[str]:
    return [a.replace("{tmp}", str(tmp)) for a in cmd]


@pytest.mark.parametrize("cmd", FILE_OUT_COMMANDS, ids=lambda c: " ".join(c[:2]))
def test_out_that_is_a_folder_is_refused(cli: Cli, tmp_path: Path, cmd: list[str]) -> None:
    folder = tmp_path / "results"
    folder.mkdir()
    line = assert_refused(cli(*_args(cmd, tmp_path), "--out", folder), folder)
    assert "is a folder" in line


@pytest.mark.parametrize("cmd", FILE_OUT_COMMANDS, ids=lambda c: " ".join(c[:2]))
def test_out_under_a_file_is_refused(cli: Cli, tmp_path: Path, cmd: list[str]) -> None:
    blocker = tmp_path / "taken"
    blocker.write_text("x")
    target = blocker / "r.json"
    assert_refused(cli(*_args(cmd, tmp_path), "--out", target), target, "not a folder")


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["reference-stress", "--artifacts", "0"], "--artifacts must be >= 1, got 0"),
        (["reference-stress", "--artifacts", "-3"], "--artifacts must be >= 1, got -3"),
        (["reference-stress", "--stride", "0"], "--stride must be >= 1, got 0"),
        (["reference-stress", "--speed", "0"], "--speed must be > 0, got 0.0"),
        (["reference-stress", "--seed", "-1"], "--seed must be >= 0, got -1"),
        (["bench", "reliability", "--runs", "0", "--out", "x.json"], "--runs must be >= 1, got 0"),
    ],
)
def test_non_positive_counts_are_refused(cli: Cli, args: list[str], needle: str) -> None:
    assert_refused(cli(*args), needle)


def test_write_out_text_makes_folders_and_names_the_path_on_failure(tmp_path: Path) -> None:
    from glareguard.cli.app import write_out_text
    from glareguard.errors import ConfigError

    out = tmp_path / "new" / "deeper" / "r.json"
    write_out_text(out, "{}")
    assert out.read_text() == "{}"
    with pytest.raises(ConfigError, match="--json .*r.json/x.json: .*r.json is not a folder"):
        write_out_text(out / "x.json", "{}", "--json")


def _corpus(tmp_path: Path, test: list[str]) -> Path:
    corpus = tmp_path / "corpus"
    corpus.mkdir()
    (corpus / "splits.json").write_text(json.dumps({"train": ["a"], "val": ["b"], "test": test}))
    return corpus


def test_model_eval_refuses_unknown_or_empty_split_and_folder_out(cli: Cli, tmp_path: Path) -> None:
    corpus = _corpus(tmp_path, [])
    assert_refused(cli("model", "eval", corpus, "--split", "nope"), "--split must be one of train, val, test")
    assert_refused(
        cli("model", "eval", corpus, "--split", "test"), corpus / "splits.json", "lists no sequences"
    )
    assert_refused(cli("model", "eval", corpus, "--split", "val", "--out", tmp_path), tmp_path, "is a folder")


def test_export_refuses_a_file_that_is_not_a_checkpoint(cli: Cli, tmp_path: Path) -> None:
    bogus = tmp_path / "bogus.pt"
    bogus.write_text("not a checkpoint")
    line = assert_refused(cli("export", bogus, "--out", tmp_path / "m.onnx"), bogus)
    assert "not a DRM-Net checkpoint" in line
    assert not (tmp_path / "m.onnx").exists()


def test_train_refuses_out_that_is_a_file(cli: Cli, tmp_path: Path) -> None:
    corpus = _corpus(tmp_path, ["c"])
    blocker = tmp_path / "taken"
    blocker.write_text("x")
    assert_refused(cli("train", corpus, "--out", blocker), blocker, "not a folder")
    folder = tmp_path / "results"
    folder.mkdir()
    res = cli("train", corpus, "--out", tmp_path / "run", "--export", folder)
    assert_refused(res, folder, "--export")
    assert not (tmp_path / "run").exists()


def test_long_messages_stay_on_one_line(cli: Cli, tmp_path: Path) -> None:
    deep = tmp_path.joinpath(*["a-rather-long-folder-name"] * 6)
    deep.mkdir(parents=True)
    line = assert_refused(cli("bench", "sim", "--frames", "1", "--out", deep), deep)
    assert len(line) > 200  # wider than any terminal default, still one line


def test_registering_twice_adds_no_commands() -> None:
    from glareguard.cli.app import _register_all, app, bench_app

    def count() -> tuple[int, int, int]:
        return len(app.registered_commands), len(app.registered_groups), len(bench_app.registered_commands)

    _register_all()
    before = count()
    _register_all()
    assert count() == before


@pytest.mark.parametrize(
    ("strides", "needle"), [("1,x", "comma-separated integers"), ("2,1", "start with 1"), ("1,9", "1..8")]
)
def test_fusion_stride_refuses_bad_strides(cli: Cli, tmp_path: Path, strides: str, needle: str) -> None:
    res = cli("bench", "fusion-stride", "--frames", "2", "--strides", strides, "--out", tmp_path / "s.json")
    assert_refused(res, needle)
    assert not (tmp_path / "s.json").exists()
