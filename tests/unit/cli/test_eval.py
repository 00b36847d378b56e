"""``glareguard eval``: unusable --out, --workers and --dataset are refused in one line, exit code 2."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from tests.unit.cli.conftest import CliResult, assert_refused, make_depth_8bit, write_tiny_recording

Cli = Callable[..., CliResult]


def test_dataset_refuses_out_that_is_a_file(cli: Cli, tmp_path: Path) -> None:
    rec = write_tiny_recording(tmp_path / "rec", with_map=True)
    blocker = tmp_path / "taken"
    blocker.write_text("x")
    line = assert_refused(cli("eval", "--dataset", rec, "--out", blocker), blocker)
    assert "not a folder" in line
    assert blocker.read_text() == "x"


def test_dataset_refuses_out_under_a_file(cli: Cli, tmp_path: Path) -> None:
    rec = write_tiny_recording(tmp_path / "rec", with_map=True)
    blocker = tmp_path / "taken"
    blocker.write_text("x")
    assert_refused(cli("eval", "--dataset", rec, "--out", blocker / "e"), blocker / "e", "not a folder")


def test_simulation_refuses_out_that_is_a_file(cli: Cli, tmp_path: Path) -> None:
    blocker = tmp_path / "taken"
    blocker.write_text("x")
    assert_refused(cli("eval", "--profile", "tiny", "--out", blocker), blocker, "not a folder")


@pytest.mark.parametrize("workers", ["0", "-2"])
def test_refuses_non_positive_workers(cli: Cli, tmp_path: Path, workers: str) -> None:
    out = tmp_path / "e"
    res = cli("eval", "--profile", "tiny", "--workers", workers, "--out", out)
    assert_refused(res, f"--workers must be >= 1, got {workers}")
    assert not out.exists()


def test_dataset_that_is_not_a_recording_fails_before_any_output(cli: Cli, tmp_path: Path) -> None:
    good = write_tiny_recording(tmp_path / "good", with_map=True)
    (tmp_path / "empty").mkdir()
    a_file = tmp_path / "file"
    a_file.write_text("x")
    out = tmp_path / "e"
    assert_refused(
        cli("eval", "--dataset", good, "--dataset", tmp_path / "empty", "--out", out), "camera.yaml"
    )
    assert_refused(cli("eval", "--dataset", a_file, "--out", out), a_file, "is not a folder")
    no_map = write_tiny_recording(tmp_path / "nomap")
    assert_refused(cli("eval", "--dataset", good, "--dataset", no_map, "--out", out), no_map, "map.yaml")
    assert not out.exists()  # every recording is checked before the output folder is made


def test_dataset_refuses_8bit_depth(cli: Cli, tmp_path: Path) -> None:
    rec = write_tiny_recording(tmp_path / "rec", with_map=True)
    make_depth_8bit(rec)
    assert_refused(
        cli("eval", "--dataset", rec, "--out", tmp_path / "e"), "000000.png is L, not a 16-bit PNG"
    )
