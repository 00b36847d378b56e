"""``glareguard reliability``: 8-bit depth and unusable --out are refused in one line, exit code 2."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
from PIL import Image

from tests.unit.cli.conftest import CliResult, assert_refused, make_depth_8bit, write_tiny_recording

Cli = Callable[..., CliResult]


def test_scores_a_16bit_recording(cli: Cli, tmp_path: Path) -> None:
    rec = write_tiny_recording(tmp_path / "rec")
    code, out, err = cli("reliability", rec, "--out", tmp_path / "r", "--threads", "1")
    assert code == 0, (out, err)
    pngs = sorted((tmp_path / "r").iterdir())
    assert [p.name for p in pngs] == ["000000.png", "000001.png"]
    assert np.asarray(Image.open(pngs[0])).dtype == np.uint16


def test_refuses_8bit_depth_like_the_recording_reader(cli: Cli, tmp_path: Path) -> None:
    rec = write_tiny_recording(tmp_path / "rec")
    make_depth_8bit(rec)
    out = tmp_path / "r"
    line = assert_refused(cli("reliability", rec, "--out", out), rec / "depth" / "000000.png")
    assert "is L, not a 16-bit PNG" in line
    assert not out.exists()  # refused before anything was written


def test_refuses_8bit_depth_from_the_console_script(tmp_path: Path) -> None:
    rec = write_tiny_recording(tmp_path / "rec")
    make_depth_8bit(rec)
    res = subprocess.run(
        [sys.executable, "-m", "glareguard", "reliability", str(rec), "--out", str(tmp_path / "r")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr
    assert res.stderr.strip().splitlines() == [
        f"error: depth image {rec / 'depth' / '000000.png'} is L, not a 16-bit PNG"
    ]


def test_refuses_out_that_is_a_file(cli: Cli, tmp_path: Path) -> None:
    rec = write_tiny_recording(tmp_path / "rec")
    blocker = tmp_path / "taken"
    blocker.write_text("x")
    line = assert_refused(cli("reliability", rec, "--out", blocker), blocker)
    assert "not a folder" in line
    assert blocker.read_text() == "x"


def test_refuses_out_under_a_file(cli: Cli, tmp_path: Path) -> None:
    rec = write_tiny_recording(tmp_path / "rec")
    blocker = tmp_path / "taken"
    blocker.write_text("x")
    assert_refused(cli("reliability", rec, "--out", blocker / "sub"), blocker / "sub", "not a folder")


def test_refuses_a_folder_that_is_not_a_recording(cli: Cli, tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    assert_refused(cli("reliability", tmp_path / "empty", "--out", tmp_path / "r"), "depth.txt is missing")


def test_refuses_an_empty_depth_list(cli: Cli, tmp_path: Path) -> None:
    rec = write_tiny_recording(tmp_path / "rec")
    (rec / "depth.txt").write_text("# timestamp filename\n", encoding="utf-8")
    assert_refused(cli("reliability", rec, "--out", tmp_path / "r"), rec / "depth.txt", "lists no frames")
    assert not (tmp_path / "r").exists()
