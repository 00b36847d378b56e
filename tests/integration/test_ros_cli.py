"""The CLI as a user runs it: ``glareguard import`` and ``glareguard ros bridge`` in subprocesses."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from glareguard.bus import BusSettings
from glareguard.bus.zenoh_transport import ZenohTransport
from glareguard.ros import messages as m
from glareguard.ros.bridge import OCCUPANCY_GRID, RmwTopicChecker, open_session, zenoh_config
from glareguard.schemas import codec, keys
from glareguard.schemas.messages import Costmap, Header, Heartbeat
from tests.integration import _rosbag_factory as f

CLI = [sys.executable, "-m", "glareguard"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_import_cli(tmp_path: Path) -> None:
    bag = f.write_bag(tmp_path / "bag", frames=3)
    done = subprocess.run(
        [*CLI, "import", str(bag), "--out", str(tmp_path / "rec")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert "frames written" in done.stdout and (tmp_path / "rec" / "groundtruth.txt").is_file()
    bad = f.write_bag(tmp_path / "bad", frames=2, color_offset_ns=50_000_000)
    done = subprocess.run(
        [*CLI, "import", str(bad), "--out", str(tmp_path / "rec2")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2
    assert "error:" in done.stderr and "unsynchronised streams" in done.stderr


def test_ros_bridge_cli_relays_costmaps(tmp_path: Path) -> None:
    bus_ep, ros_ep = f"tcp/127.0.0.1:{_free_port()}", f"tcp/127.0.0.1:{_free_port()}"
    occ = np.zeros((10, 12), np.int8)
    occ[2, 3] = 100
    with ZenohTransport(BusSettings(mode="peer", listen=[bus_ep], connect=[])) as bus:
        heartbeats = bus.subscribe(keys.status("r7", "ros"), capacity=8)
        proc = subprocess.Popen(
            [*CLI, "ros", "bridge", "--duration-s", "60",
             "--set", f"bus.connect=[{bus_ep}]", "--set", "bus.listen=[]",
             "--set", f"ros.listen=[{ros_ep}]", "--set", "ros.connect=[]", "--set", "robot_id=r7",
             # no SlowdownTrigger is published here: keep the relay's watchdog (tested on its own in
             # test_relay_watchdog) from turning its heartbeat degraded while this test reads it
             "--set", "stale_after_s=60"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        session = None
        try:
            deadline = time.monotonic() + 60
            # The bridge prints "relaying ..." once its sinks are open (RosBridge listening on ros_ep).
            assert proc.stdout is not None
            first = proc.stdout.readline()
            assert first.startswith("relaying glareguard/r7"), first + proc.communicate()[1]
            session = open_session(zenoh_config("client", connect=[ros_ep]))
            checker = RmwTopicChecker(
                session, 0, "/glareguard/costmap", OCCUPANCY_GRID, m.decode_occupancy_grid
            )
            pub = bus.publisher(keys.costmap("r7"))
            seq = 0
            # Costmaps are periodic: keep publishing until one arrives (the relay may still be subscribing).
            while not checker.wait_for(1, 0.25):
                assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()[1]
                seq += 1
                cm = Costmap(
                    header=Header(robot_id="r7", seq=seq, stamp_ns=seq * 1_000_000),
                    resolution_m=0.1, origin_xy_m=(0.0, 0.0), occupancy=occ,
                    costs=np.where(occ == 100, 254, 0).astype(np.uint8), method="drm_rgf",
                    low_reliability_ratio=0.0, degraded=False,
                )  # fmt: skip
                pub.put(codec.encode(cm))
            grid = checker.received[0].message
            assert np.array_equal(grid.data, occ) and grid.info.resolution == np.float32(0.1)
            checker.close()
            # The relay is a service like the others: it heartbeats as "ros" with its counters.
            hb = None
            while hb is None or hb.counters.get("costmap", 0) < 1:
                sample = heartbeats.recv(timeout_s=5.0)
                assert sample is not None, "no heartbeat from the ros service"
                hb = codec.decode(sample.payload, Heartbeat)
            assert hb.service == "ros" and hb.state == "ok" and hb.mode == "ros"
        finally:
            if session is not None:
                session.close()  # type: ignore[no-untyped-call]
            proc.terminate()
            out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert '"costmap":' in out


def test_record_cli_writes_a_replayable_mcap(tmp_path: Path) -> None:
    from glareguard.interop.busmcap import iter_bus_messages

    bus_ep = f"tcp/127.0.0.1:{_free_port()}"
    out = tmp_path / "run.mcap"
    occ = np.zeros((4, 5), np.int8)
    with ZenohTransport(BusSettings(mode="peer", listen=[bus_ep], connect=[])) as bus:
        heartbeats = bus.subscribe(keys.status("r8", "ros"), capacity=8)
        proc = subprocess.Popen(
            [*CLI, "record", "--out", str(out), "--robot", "r8", "--connect", bus_ep, "--mode", "peer",
             "--duration-s", "60"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        try:
            assert proc.stdout is not None
            assert proc.stdout.readline().startswith("recording glareguard/r8"), proc.communicate()[1]
            pub = bus.publisher(keys.costmap("r8"))
            seq, recorded = 0, 0
            deadline = time.monotonic() + 60
            # Publish (costmaps are periodic) until the recorder's heartbeat counts one recorded.
            while recorded < 1:
                assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()[1]
                seq += 1
                cm = Costmap(
                    header=Header(robot_id="r8", seq=seq, stamp_ns=seq), resolution_m=0.1, origin_xy_m=(0.0, 0.0),
                    occupancy=occ, costs=np.zeros((4, 5), np.uint8), method="drm_rgf",
                    low_reliability_ratio=0.0, degraded=False,
                )  # fmt: skip
                pub.put(codec.encode(cm))
                sample = heartbeats.recv(timeout_s=0.5)
                if sample is not None:
                    recorded = codec.decode(sample.payload, Heartbeat).counters.get("recorded", 0)
        finally:
            proc.terminate()
            stdout, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert "wrote" in stdout
    msgs = list(iter_bus_messages(out))
    assert msgs and all(k == "glareguard/r8/costmap" for k, _, _ in msgs if "/status/" not in k)
    seqs = [codec.decode(p, Costmap).header.seq for k, _, p in msgs if k.endswith("/costmap")]
    assert seqs == sorted(seqs) and seqs[-1] <= seq
