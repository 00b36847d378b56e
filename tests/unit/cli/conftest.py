"""Run the real ``glareguard`` entry point in-process and build tiny recordings for it."""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from glareguard.camera import Intrinsics
from glareguard.recording import RecordingFrame, ReferenceMap, write_recording

K = Intrinsics(width=32, height=24, fx=20.0, fy=20.0, cx=16.0, cy=12.0, depth_scale=1000.0)

CliResult = tuple[int, str, str]  # exit code, stdout, stderr


@pytest.fixture
def cli(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> Callable[..., CliResult]:
    """``cli("sim", "--width", "0")`` runs ``glareguard.cli.app.main`` as the console script does.

    Any exception other than the SystemExit that main() ends with (a would-be traceback) fails the test.
    """
    from glareguard.cli.app import main

    def run(*args: str | Path) -> CliResult:
        monkeypatch.setattr(sys, "argv", ["glareguard", *map(str, args)])
        capsys.readouterr()
        with pytest.raises(SystemExit) as done:
            main()
        out = capsys.readouterr()
        code = done.value.code
        return (code if isinstance(code, int) else 1), out.out, out.err

    return run


def assert_refused(res: CliResult, *needles: str | Path) -> str:
    """Exit code 2, one ``error: ...`` line on stderr naming every needle, no traceback; the line."""
    code, out, err = res
    assert code == 2, (code, out, err)
    assert "Traceback" not in out + err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    for n in needles:
        assert str(n) in lines[0], (n, lines[0])
    return lines[0]


def write_tiny_recording(path: Path, frames: int = 2, with_map: bool = False) -> Path:
    """A 32x24 TUM recording (rgb, 16-bit depth at 2 m, poses; a Nav2 map on request)."""
    rng = np.random.default_rng(0)
    out = [
        RecordingFrame(
            timestamp=i / 30.0,
            rgb=rng.integers(0, 256, (*K.shape, 3), dtype=np.uint8),
            depth_m=np.full(K.shape, 2.0, np.float32),
            T_world_camera=np.eye(4),
        )
        for i in range(frames)
    ]
    ref = ReferenceMap(np.zeros((10, 10), bool), (-0.25, -0.25), 0.05) if with_map else None
    return write_recording(path, K, out, reference_map=ref)


def make_depth_8bit(rec: Path) -> None:
    """Replace every depth PNG of ``rec`` by an 8-bit (mode L) one of the same size."""
    for f in sorted((rec / "depth").iterdir()):
        Image.fromarray(np.full(K.shape, 2, np.uint8)).save(f)
