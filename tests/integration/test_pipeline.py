"""The whole pipeline as separate processes over real Zenoh on loopback, with the shipped DRM-Net (or,
until it ships, a stand-in graph with its contract) on real ONNX Runtime and the monitor through real
uvicorn: frames in -> costmap out; bad messages dropped;
killing the reliability service turns /health degraded and the fusion fallback on within 3 s;
restarting it recovers."""

from __future__ import annotations

import hashlib
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import httpx
import msgpack
import pytest

from glareguard.bus import BusSettings
from glareguard.bus.zenoh_transport import ZenohTransport
from glareguard.launch.supervisor import Supervisor, UpOptions
from glareguard.schemas import codec, keys
from glareguard.schemas.messages import Costmap
from tests.integration.conftest import free_port, get_health, wait_for

RID = "itest"


def _next_drm_rgf(sub: Any, timeout_s: float, what: str) -> Costmap:
    """The next costmap fused with its reliability map (one whose map was skipped or late is not)."""

    def take() -> Costmap | None:
        s = sub.recv(timeout_s=0.5)
        cm = None if s is None else codec.decode(s.payload, Costmap)
        return cm if cm is not None and cm.method == "drm_rgf" else None

    return wait_for(take, timeout_s, what)


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_pipeline_end_to_end_bad_messages_kill_and_restart(tmp_path: Path, model_path: Path) -> None:
    model = model_path
    router = f"tcp/127.0.0.1:{free_port()}"
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    opts = UpOptions(
        robot_id=RID,
        router=router,
        monitor_port=port,
        rate_hz=15.0,
        prerender_frames=8,
        log_dir=tmp_path,
        overrides={
            "fusion": ["reliability_timeout_s=1.0"],
            "monitor": ["heartbeat_stale_s=1.5"],
            "reliability": [f"model_path={model}"],
        },
    )
    with Supervisor(opts) as sup:
        wait_for(lambda: get_health(base)[0] == 200, 120.0, "/health 200 after start-up")
        # /health names the bytes the reliability service runs, hashed independently here
        served = get_health(base)[1]["services"]["reliability"]["detail"]
        assert served == f"model {model.stem} sha256 {hashlib.sha256(model.read_bytes()).hexdigest()}"
        # a subscriber in another process (this one) receives costmaps on the documented key
        with ZenohTransport(BusSettings(mode="peer", connect=[router])) as bus:
            sub = bus.subscribe(keys.costmap(RID), capacity=64)
            cm = _next_drm_rgf(sub, 10.0, "a drm_rgf costmap over zenoh")
            assert cm.header.robot_id == RID and cm.method == "drm_rgf" and not cm.fallback
            assert cm.shape == (240, 240) and cm.resolution_m == 0.05
            late = bus.query(keys.costmap(RID), timeout_s=2.0)  # a late joiner asks for the latest
            assert len(late) == 1 and codec.decode(late[0].payload, Costmap).header.seq >= cm.header.seq

            # bad messages on both inputs: counted, dropped, the pipeline keeps going
            frames = bus.publisher(keys.rgbd(RID))
            maps = bus.publisher(keys.reliability(RID))

            def fusion_bad() -> int:
                svc = get_health(base)[1].get("services", {}).get("fusion", {})
                return int(svc.get("counters", {}).get("bad_messages", 0))

            real = codec.peek(codec.encode(cm))  # a well-formed message, then spoiled
            real["header"]["schema_version"] = 99
            wrong_version = msgpack.packb(real, use_bin_type=True)
            real["header"]["schema_version"] = 1
            real["type"] = "RgbdFrame"  # a costmap body posing as a frame: wrong fields and shapes
            wrong_shape = msgpack.packb(real, use_bin_type=True)
            oversized = b"\xc6" + (20 * 1024 * 1024).to_bytes(4, "big") + bytes(20 * 1024 * 1024)
            junk = [b"garbage", b"\x81\xa4type\xa8RgbdFrame", wrong_version, wrong_shape, oversized]
            # one key at a time: the subscriptions hold 8 samples, so a burst on both could overwrite some
            for payload in junk:
                frames.put(payload)
            wait_for(lambda: fusion_bad() >= len(junk), 10.0, "fusion counting the bad frames")
            for payload in junk:
                maps.put(payload)

            wait_for(lambda: fusion_bad() >= 2 * len(junk), 10.0, "fusion counting the bad messages")
            sub.drain()
            after = codec.decode(
                wait_for(lambda: sub.recv(timeout_s=0.5), 5.0, "costmaps after junk").payload, Costmap
            )
            assert after.header.seq > cm.header.seq

            # kill the reliability service: degraded + fallback within 3 s
            sup.kill("reliability", signal.SIGKILL)
            t_kill = time.monotonic()

            def degraded_and_fallback() -> bool:
                code, body = get_health(base)
                fusion = body.get("services", {}).get("fusion", {})
                return code == 503 and fusion.get("state") == "fallback"

            wait_for(degraded_and_fallback, 3.0, "/health degraded and fusion fallback")
            elapsed = time.monotonic() - t_kill
            assert elapsed <= 3.0
            body = get_health(base)[1]
            assert body["services"]["reliability"]["alive"] is False
            fb = codec.decode(
                wait_for(lambda: sub.recv(timeout_s=0.5), 5.0, "fallback costmap").payload, Costmap
            )
            sub.drain()
            fb = codec.decode(
                wait_for(lambda: sub.recv(timeout_s=0.5), 5.0, "fallback costmap").payload, Costmap
            )
            assert fb.fallback and fb.method == "validity_gating"

            # restart: recovery
            sup.spawn("reliability")
            wait_for(lambda: get_health(base)[0] == 200, 90.0, "/health 200 after restart")
            sub.drain()
            back = _next_drm_rgf(sub, 5.0, "a drm_rgf costmap after restart")
            assert not back.fallback and back.method == "drm_rgf"
            slow = httpx.get(f"{base}/slowdown", timeout=2.0).json()
            reasons = [t["reason"] for t in slow["transitions"]]
            # after the fallback the ungated costmaps of the last second keep the slow-down on a moment
            assert "reliability_stale" in reasons and reasons[-1] in (
                "clear",
                "low_reliability",
                "ungated_frames",
            )
    # everything stopped cleanly
    assert all(c.proc.returncode is not None for c in sup.children.values())
    assert [n for n, code in sup.exits if n != "reliability"] == []


@pytest.mark.slow
@pytest.mark.timeout(180)
def test_glareguard_up_ends_cleanly_on_ctrl_c(tmp_path: Path, model_path: Path) -> None:
    model = model_path
    router_port, port = free_port(), free_port()
    cmd = [
        sys.executable,
        "-m",
        "glareguard",
        "up",
        "--router",
        f"tcp/127.0.0.1:{router_port}",
        "--monitor-port",
        str(port),
        "--log-dir",
        str(tmp_path),
        "--set",
        "source:sim.prerender_frames=8",
        "--set",
        f"reliability:model_path={model}",
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        wait_for(lambda: get_health(f"http://127.0.0.1:{port}")[0] == 200, 120.0, "glareguard up healthy")
        proc.send_signal(signal.SIGINT)
        t0 = time.monotonic()
        out, _ = proc.communicate(timeout=15)
        took = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, out.decode(errors="replace")[-2000:]
    assert took < 8.0
    assert b"stopped after" in out
    assert get_health(f"http://127.0.0.1:{port}")[0] == 0  # the monitor is gone too
    for name in ("source", "reliability", "fusion", "monitor"):
        assert (tmp_path / f"{name}.log").is_file()
