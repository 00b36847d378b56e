"""``glareguard sim --cameras N``: a rig recording of the first N cameras of the standard rig."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from glareguard.recording import read_rig
from tests.unit.cli.conftest import CliResult, assert_refused

Cli = Callable[..., CliResult]
SMALL = ["--width", "16", "--height", "12", "--frames", "2"]


def test_sim_cameras_writes_a_rig_recording(cli: Cli, tmp_path: Path) -> None:
    out = tmp_path / "rig"
    res = cli("sim", *SMALL, "--cameras", "3", "--out", out)
    assert res[0] == 0, res
    rig = read_rig(out)
    assert rig.cameras == ["front", "left", "right"] and len(rig) == 6
    assert all(rig.recordings[c].has_poses for c in rig.cameras)


def test_sim_cameras_out_of_range_is_refused(cli: Cli, tmp_path: Path) -> None:
    out = tmp_path / "rig"
    assert_refused(cli("sim", *SMALL, "--cameras", "5", "--out", out), "--cameras must be 1-4")
    assert not out.exists()
