"""``glareguard import BAG --out DIR --camera ID=DEPTH ...``: a rig recording, and refusals."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from glareguard.recording import read_rig
from tests.unit.cli.conftest import CliResult, assert_refused

pytest.importorskip("rosbags")
pytest.importorskip("mcap")

from tests.unit.recording.test_rig_import import CAMS, _write_bag

Cli = Callable[..., CliResult]


def test_import_cli_with_cameras_writes_a_rig(tmp_path: Path, cli: Cli) -> None:
    bag = _write_bag(tmp_path / "bag", frames=2)
    specs = [f"--camera={c}=/{c}/camera/aligned_depth_to_color/image_raw" for c, *_ in CAMS]
    code, out, err = cli("import", bag, "--out", tmp_path / "rig", *specs)
    assert code == 0, (out, err)
    assert read_rig(tmp_path / "rig").cameras == ["front", "left"]
    res = cli("import", bag, "--out", tmp_path / "rig2", specs[0], "--depth-topic", "/x")
    assert_refused(res, "--camera names each camera's topics")
    assert_refused(cli("import", bag, "--out", tmp_path / "rig2", "--camera", "front"), "ID=DEPTH_TOPIC")
    assert not (tmp_path / "rig2").exists()
