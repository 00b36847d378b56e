"""A reliability service that keeps up with too few frames, end to end: the real fusion node (real RGF
engine) reuses another frame's map for most frames, every costmap says which map gated it, and the real
monitor behind uvicorn answers 503 ``reliability_reused`` until every frame has its own map again."""

from __future__ import annotations

import threading
import time
from typing import Any

import numpy as np

from glareguard.bus import BusSettings
from glareguard.bus.service import run_steps
from glareguard.bus.zenoh_transport import ZenohTransport
from glareguard.camera import D435_848x480
from glareguard.schemas import codec, keys
from glareguard.schemas.messages import Costmap, Header, ReliabilityMap, RgbdFrame
from glareguard.services.fusion.node import FusionNode
from glareguard.services.fusion.node_settings import FusionServiceSettings
from glareguard.services.monitor.node import MonitorNode
from glareguard.services.monitor.settings import MonitorSettings
from tests.integration.conftest import free_port, get_health, wait_for

RID = "reusecheck"
K = D435_848x480.scaled(212, 120)  # small frames: the rules, not the throughput, are under test
POSE = np.array([[0, 0, 1, 0], [-1, 0, 0, 0], [0, -1, 0, 0.5], [0, 0, 0, 1]], dtype=np.float64)


def test_mostly_reused_maps_turn_health_503_and_back(router_endpoint: str) -> None:
    port = free_port()
    peer = BusSettings(mode="peer", connect=[router_endpoint])
    mon = MonitorSettings(robot_id=RID, port=port, bus=peer, expected_services=["fusion"])
    # reuse within 0.2 s: with one map in 6 frames at 30 Hz, 5 of 6 costmaps are gated by a reused map
    fus = FusionServiceSettings(robot_id=RID, bus=peer, warmup=False, reuse_max_age_s=0.2)
    stop = threading.Event()
    with (
        ZenohTransport(BusSettings(mode="router", listen=[router_endpoint], connect=[])),
        ZenohTransport(peer) as mon_bus,
        ZenohTransport(peer) as fusion_bus,
        ZenohTransport(peer) as client,
    ):
        node = FusionNode(fus, fusion_bus)
        monitor = MonitorNode(mon, mon_bus)
        workers = [
            threading.Thread(target=run_steps, args=(node, stop, 0.01), daemon=True),
            threading.Thread(target=monitor.serve, args=(stop,), daemon=True),
        ]
        for w in workers:
            w.start()
        try:
            sub = client.subscribe(keys.costmap(RID), capacity=256)
            camera = _Camera(client)
            base = f"http://127.0.0.1:{port}"

            def reasons_after(frames: int, map_every: int) -> tuple[int, dict[str, Any]] | None:
                for _ in range(frames):
                    camera.shoot(map_every)
                code, body = get_health(base)
                return None if code == 0 else (code, body)  # 0: uvicorn not listening yet

            def reused_503() -> tuple[int, dict[str, Any]] | None:
                got = reasons_after(6, map_every=6)
                return got if got is not None and "reliability_reused" in got[1]["reasons"] else None

            code, body = wait_for(reused_503, 20.0, "/health 503 reliability_reused")
            assert code == 503 and body["gated_share"] == 1.0, body
            assert body["reused_share"] > 0.75 and 0 < body["max_reliability_offset_ms"] <= 200.0, body
            seen = [codec.decode(s.payload, Costmap) for s in sub.drain()]
            reused = [c for c in seen if c.reliability_seq not in (None, c.header.seq)]
            assert reused and all(c.gated and c.reliability_offset_ms for c in reused)
            # each reused map is an earlier frame's, within fusion's bound
            assert all(0 < c.header.seq - c.reliability_seq <= 6 for c in reused if c.reliability_seq)
            assert all(c.reliability_offset_ms <= 200.0 for c in reused if c.reliability_offset_ms)

            def own_200() -> tuple[int, dict[str, Any]] | None:
                got = reasons_after(6, map_every=1)
                return got if got is not None and got[0] == 200 else None

            code, body = wait_for(own_200, 20.0, "/health 200 once every frame has its map")
            assert body["reasons"] == [] and body["reused_share"] <= 0.75, body
        finally:
            stop.set()
            for w in workers:
                w.join(timeout=10.0)


class _Camera:
    """Frames at 30 Hz of a wall 2 m ahead, a map for every ``map_every``-th frame."""

    def __init__(self, bus: ZenohTransport) -> None:
        self.frames = bus.publisher(keys.rgbd(RID))
        self.maps = bus.publisher(keys.reliability(RID))
        self.seq = 0
        self.depth = np.full(K.shape, 2.0, np.float32)
        self.next_s = time.monotonic()

    def shoot(self, map_every: int) -> None:
        self.next_s += 1 / 30
        time.sleep(max(0.0, self.next_s - time.monotonic()))  # camera pacing, not a wait for a result
        h = Header(robot_id=RID, seq=self.seq, stamp_ns=time.time_ns())
        self.frames.put(codec.encode(RgbdFrame.from_metres(h, K, self.depth, POSE)))
        if self.seq % map_every == 0:
            rm = ReliabilityMap.quantise(h, np.ones(K.shape, np.float32), "ones", 0.3)
            self.maps.put(codec.encode(rm))
        self.seq += 1
