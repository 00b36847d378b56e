"""``glareguard sim``, ``sim stats``, ``sim corpus``, ``sim figures``: bad sizes, counts and outputs."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from tests.unit.cli.conftest import CliResult, assert_refused

Cli = Callable[..., CliResult]
SMALL = ["--width", "32", "--height", "24"]


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--width", "0", "--height", "24"], "--width must be >= 1, got 0"),
        (["--width", "-5", "--height", "24"], "--width must be >= 1, got -5"),
        (["--width", "32", "--height", "0"], "--height must be >= 1, got 0"),
        (["--frames", "0", *SMALL], "--frames must be >= 1, got 0"),
    ],
)
def test_sim_refuses_non_positive_sizes_and_counts(
    cli: Cli, tmp_path: Path, args: list[str], needle: str
) -> None:
    out = tmp_path / "rec"
    assert_refused(cli("sim", "--frames", "2", *args, "--out", out), needle)
    assert not out.exists()


@pytest.mark.parametrize("overwrite", [[], ["--overwrite"]])
def test_sim_refuses_out_that_is_a_file(cli: Cli, tmp_path: Path, overwrite: list[str]) -> None:
    blocker = tmp_path / "taken"
    blocker.write_text("x")
    res = cli("sim", "--frames", "1", *SMALL, *overwrite, "--out", blocker)
    assert_refused(res, blocker, "exists and is not a folder")
    assert blocker.read_text() == "x"  # --overwrite replaces a recording, never a file


@pytest.mark.parametrize("size", [["--width", "0", "--height", "24"], ["--width", "32", "--height", "-1"]])
def test_sim_stats_refuses_non_positive_size(cli: Cli, size: list[str]) -> None:
    assert_refused(
        cli("sim", "stats", "--scene", "corridor", "--glare", "L0", "--frames", "1", *size), "must be >= 1"
    )


def test_sim_stats_refuses_json_that_is_a_folder_before_rendering(cli: Cli, tmp_path: Path) -> None:
    args = ["sim", "stats", "--scene", "corridor", "--glare", "L0", "--frames", "1", *SMALL]
    line = assert_refused(cli(*args, "--json", tmp_path), tmp_path)
    assert "--json" in line and "is a folder" in line
    blocker = tmp_path / "taken"
    blocker.write_text("x")
    assert_refused(cli(*args, "--json", blocker / "s.json"), blocker / "s.json", "not a folder")


def test_sim_corpus_refuses_non_positive_size(cli: Cli, tmp_path: Path) -> None:
    res = cli("sim", "corpus", "--out", tmp_path / "c", "--sequences", "9", "--frames", "1", "--height", "0")
    assert_refused(res, "--height must be >= 1, got 0")
    assert not (tmp_path / "c").exists()


def test_sim_corpus_refuses_out_that_is_a_file(cli: Cli, tmp_path: Path) -> None:
    blocker = tmp_path / "taken"
    blocker.write_text("x")
    res = cli("sim", "corpus", "--out", blocker, "--sequences", "9", "--frames", "1", *SMALL)
    assert_refused(res, blocker)


def test_sim_figures_refuses_out_that_is_a_file(cli: Cli, tmp_path: Path) -> None:
    blocker = tmp_path / "taken"
    blocker.write_text("x")
    assert_refused(cli("sim", "figures", "--out", blocker), blocker, "not a folder")
