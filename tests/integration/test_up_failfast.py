"""`glareguard up` as a user runs it: every start-up mistake ends it within 20 s with a non-zero exit
code and one line naming the service, the setting, the value and where it came from; a replay
processes every frame of its input and ends; SIGKILL of `up` leaves no service behind."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import psutil
import pytest
from PIL import Image

from glareguard.camera import Intrinsics
from glareguard.recording import RecordingFrame, write_recording
from tests.integration.conftest import free_port, wait_for

K = Intrinsics(width=424, height=240, fx=307.0, fy=307.0, cx=212.0, cy=120.0, depth_scale=1000.0)


def _recording(path: Path, n: int) -> Path:
    """A camera driving down a corridor towards a wall: a floor, the wall at 3 m, poses that move."""
    rng = np.random.default_rng(0)
    frames = []
    for i in range(n):
        depth = np.full(K.shape, 3.0 - 0.01 * i, np.float32)
        depth[K.height // 2 :, :] = 1.2  # the floor
        depth[rng.random(K.shape) < 0.05] = 0.0  # a few holes
        pose = np.array([[0, 0, 1, 0.01 * i], [-1, 0, 0, 0], [0, -1, 0, 0.3], [0, 0, 0, 1]], dtype=np.float64)
        frames.append(
            RecordingFrame(
                timestamp=i / 30.0,
                rgb=rng.integers(0, 256, (*K.shape, 3), dtype=np.uint8),
                depth_m=depth,
                T_world_camera=pose,
            )
        )
    return write_recording(path, K, frames)


def _up_cmd(log_dir: Path, *args: str) -> list[str]:
    """`python -m glareguard up` on a free router port, logs in ``log_dir``, then ``args``."""
    router = f"tcp/127.0.0.1:{free_port()}"
    return [sys.executable, "-m", "glareguard", "up", "--router", router, "--log-dir", str(log_dir), *args]


def _small_pipeline(log_dir: Path, port: int, model_path: Path, *args: str) -> list[str]:
    """`up` with a tiny pre-rendered trajectory and the test model, the monitor on ``port``."""
    sets = ["--set", "source:sim.prerender_frames=4", "--set", f"reliability:model_path={model_path}"]
    return _up_cmd(log_dir, "--monitor-port", str(port), *args, *sets)


def _up(args: list[str], log_dir: Path, timeout_s: float = 60.0) -> tuple[int, str, float]:
    cmd = _up_cmd(log_dir, *args)
    if "--monitor-port" not in args:
        cmd += ["--monitor-port", str(free_port())]
    t0 = time.monotonic()
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s, stdin=subprocess.DEVNULL)
    return proc.returncode, proc.stdout + proc.stderr, time.monotonic() - t0


def _error_line(out: str) -> str:
    lines = [ln for ln in out.splitlines() if ln.startswith("error: ")]
    assert len(lines) == 1, out[-3000:]
    return lines[0]


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("recs")
    good = _recording(root / "good", 4)
    corrupt = _recording(root / "corrupt", 4)
    (corrupt / "depth" / "000000.png").write_bytes(b"\x89PNG\r\n\x1a\n this is not a png")
    eight = _recording(root / "eight", 4)
    Image.fromarray(np.zeros(K.shape, np.uint8)).save(eight / "depth" / "000000.png")
    partial = _recording(root / "partial", 4)
    cam = partial / "camera.yaml"
    cam.write_text(
        "\n".join(ln for ln in cam.read_text().splitlines() if not ln.strip().startswith("image_width"))
    )
    truncated = root / "truncated.onnx"
    from glareguard.services.reliability.model_file import DEFAULT_MODEL_PATH

    truncated.write_bytes(DEFAULT_MODEL_PATH.read_bytes()[:5000])
    return {"good": good, "corrupt": corrupt, "eight": eight, "partial": partial, "model": truncated}


# (flags, what the one error line must contain)
MISTAKES: list[tuple[list[str], list[str]]] = [
    (["--scene", "atlantis"], ["source", "sim.scene='atlantis'", "--scene"]),
    (["--glare", "L9"], ["source", "sim.glare='L9'", "--glare"]),
    (["--rate", "-5"], ["source", "rate_hz=-5", "--rate"]),
    (["--rate", "0"], ["source", "rate_hz=0", "--rate"]),
    (["--set", "fusion:fusion.rgf.rule=banana"], ["fusion", "banana", "--set fusion:fusion.rgf.rule=banana"]),
    (["--set", "fusion:nosuchkey=1"], ["fusion", "nosuchkey=1", "--set fusion:nosuchkey=1"]),
    (["--set", "nosuchservice:x=1"], ["nosuchservice:x=1", "SERVICE:key.sub=value"]),
    (["--set", "fusion:banana"], ["fusion:banana", "SERVICE:key.sub=value"]),
    (["--source", "/nonexistent/recording"], ["--source", "/nonexistent/recording"]),
]


@pytest.mark.slow
@pytest.mark.timeout(120)
@pytest.mark.parametrize(("flags", "expect"), MISTAKES, ids=[" ".join(m[0]) for m in MISTAKES])
def test_settings_mistakes_fail_fast(tmp_path: Path, flags: list[str], expect: list[str]) -> None:
    code, out, took = _up(flags, tmp_path)
    assert code != 0 and took < 20.0, out[-2000:]
    line = _error_line(out)
    for word in expect:
        assert word in line, line
    assert "Traceback" not in out


@pytest.mark.slow
@pytest.mark.timeout(120)
@pytest.mark.parametrize(
    ("case", "expect"),
    [
        ("model", ["reliability", "model_path=", "--set reliability:model_path="]),
        ("corrupt", ["source", "recording.path=", "--source", "000000.png"]),
        ("eight", ["source", "recording.path=", "--source", "not a 16-bit PNG"]),
        ("partial", ["source", "recording.path=", "--source", "camera.yaml"]),
    ],
)
def test_start_up_failures_of_a_service_stop_everything(
    tmp_path: Path, recordings: dict[str, Path], case: str, expect: list[str]
) -> None:
    if case == "model":
        flags = ["--set", f"reliability:model_path={recordings['model']}"]
    else:
        flags = ["--source", str(recordings[case])]
    code, out, took = _up(flags, tmp_path)
    assert code != 0 and took < 20.0, out[-2000:]
    line = _error_line(out)
    for word in expect:
        assert word in line, line
    assert "Traceback" not in out


@pytest.mark.slow
@pytest.mark.timeout(120)
def test_monitor_port_in_use_fails_and_names_the_port(tmp_path: Path, recordings: dict[str, Path]) -> None:
    with socket.socket() as other:  # another server already has the port
        other.bind(("127.0.0.1", 0))
        other.listen()
        port = other.getsockname()[1]
        code, out, took = _up(["--monitor-port", str(port), "--source", str(recordings["good"])], tmp_path)
    assert code != 0 and took < 20.0, out[-2000:]
    line = _error_line(out)
    assert "monitor" in line and f"port={port}" in line and "--monitor-port" in line, line
    assert f"http://127.0.0.1:{port}" not in out.replace(line, "")  # no banner pointing at the other


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_replay_processes_every_frame_and_ends(tmp_path: Path, model_path: Path) -> None:
    rec = _recording(tmp_path / "rec90", 90)
    code, out, _ = _up(
        ["--source", str(rec), "--set", f"reliability:model_path={model_path}"], tmp_path / "logs", 180.0
    )
    assert code == 0, out[-3000:]
    assert "end of input" in out
    flat = " ".join(out.split())
    assert (
        "90 frames published, 90 costmaps received (100.0 % gated: 90 by their own reliability map, "
        "0 by a reused one, 0 ungated,"
    ) in flat, out[-2000:]
    # every frame got its own map: none skipped by the reliability service, none without one in fusion
    assert (
        "reliability skipped 0 frames; fusion had no own map for 0 frames (0 gated by a reused map, "
        "0 fused ungated, 0 not fused; last heartbeat)"
    ) in flat, out[-2000:]


@pytest.mark.slow
@pytest.mark.timeout(180)
def test_services_do_not_outlive_a_killed_up(tmp_path: Path, model_path: Path) -> None:
    port = free_port()
    cmd = _small_pipeline(tmp_path, port, model_path)
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        parent = psutil.Process(proc.pid)

        def all_running() -> list[psutil.Process] | None:
            kids = parent.children()
            names = " ".join(" ".join(k.cmdline()) for k in kids)
            return kids if all(f"service {n}" in names for n in ("monitor", "fusion", "source")) else None

        kids = wait_for(all_running, 90.0, "every service running")
        os.kill(proc.pid, signal.SIGKILL)  # as a supervisor or the OOM killer would
        proc.wait(timeout=10)

        def lingering() -> list[psutil.Process]:
            out = []
            for k in kids:
                try:
                    if k.is_running() and k.status() != psutil.STATUS_ZOMBIE:
                        out.append(k)
                except psutil.NoSuchProcess:
                    continue
            return out

        # the runner's stop deadline (10 s) ends a stuck service; 30 s leaves a loaded host room
        deadline = time.monotonic() + 30.0
        while lingering() and time.monotonic() < deadline:
            time.sleep(0.05)  # polling interval of a deadline loop
        left = lingering()
        if left:
            for k in left:
                with contextlib.suppress(psutil.Error):
                    k.send_signal(signal.SIGUSR1)  # the runner's faulthandler: stacks into the log
            time.sleep(1.0)  # the stacks are written asynchronously by the signalled process
            logs = "\n".join(
                f"--- {f.name}\n{f.read_text(errors='replace')[-4000:]}" for f in tmp_path.glob("*.log")
            )
            pytest.fail(
                f"services outlived the killed up by 30 s: {[' '.join(k.cmdline()[3:5]) for k in left]}\n{logs}"
            )
        # a service its stop deadline had to end did stop, but was stuck: say where, visibly
        for f in tmp_path.glob("*.log"):
            text = f.read_text(errors="replace")
            if "Timeout (0:" in text:
                warnings.warn(f"{f.name}: ended by its stop deadline\n{text[-3000:]}", stacklevel=1)
    finally:
        if proc.poll() is None:
            proc.kill()
        for k in psutil.Process().children(recursive=True):
            if k.pid != proc.pid:
                k.kill()


@pytest.mark.slow
@pytest.mark.timeout(180)
@pytest.mark.parametrize("policy", ["restart", "stop"])
def test_a_service_that_dies_later_is_restarted_or_stops_everything(
    tmp_path: Path, model_path: Path, policy: str
) -> None:
    import httpx

    port = free_port()
    cmd = _small_pipeline(tmp_path, port, model_path, "--on-exit", policy)
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        parent = psutil.Process(proc.pid)

        def reliability_pids() -> set[int]:
            pids = set()
            for k in parent.children():
                try:
                    if k.status() != psutil.STATUS_ZOMBIE and "service reliability" in " ".join(k.cmdline()):
                        pids.add(k.pid)
                except psutil.Error:  # it exited meanwhile
                    continue
            return pids

        def healthy() -> bool:
            try:
                return httpx.get(f"http://127.0.0.1:{port}/health", timeout=1.0).status_code == 200
            except httpx.TransportError:
                return False

        wait_for(healthy, 120.0, "/health 200: every service up")
        first = reliability_pids()
        assert len(first) == 1
        os.kill(next(iter(first)), signal.SIGKILL)
        if policy == "restart":
            wait_for(lambda: reliability_pids() - first, 60.0, "a new reliability process")
            proc.send_signal(signal.SIGINT)
            out, _ = proc.communicate(timeout=30)
            assert proc.returncode == 0, out[-2000:]
            flat = " ".join(out.split())
            assert "reliability exited: killed by SIGKILL (code -9)" in flat, out[-2000:]
            assert "restarting reliability (1 of 3)" in flat
        else:
            out, _ = proc.communicate(timeout=30)
            assert proc.returncode == 2, out[-2000:]
            assert _error_line(out) == "error: service reliability exited: killed by SIGKILL (code -9)"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
