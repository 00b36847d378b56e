"""A costmap published over Zenoh by the real fusion node, decoded in Node.js with @msgpack/msgpack:
the payload needs no Python (arrays are raw little-endian bytes with dtype and shape)."""

from __future__ import annotations

import json
import shutil
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from glareguard.bus import BusSettings, Sample
from glareguard.bus.service import run_steps
from glareguard.bus.zenoh_transport import ZenohTransport
from glareguard.camera import D435_848x480
from glareguard.schemas import codec, keys
from glareguard.schemas.messages import Costmap, Header, ReliabilityMap, RgbdFrame
from glareguard.services.fusion.node import FusionNode
from glareguard.services.fusion.node_settings import FusionServiceSettings
from tests.integration.conftest import wait_for

JS = Path(__file__).resolve().parents[1] / "js"
NODE = shutil.which("node")


@pytest.mark.skipif(NODE is None, reason="node is not installed")
@pytest.mark.skipif(
    not (JS / "node_modules" / "@msgpack").is_dir(), reason="run `npm ci --prefix tests/js` first"
)
def test_nodejs_decodes_a_costmap_from_zenoh(router_endpoint: str, tmp_path: Path) -> None:
    rid = "jscheck"
    peer = BusSettings(mode="peer", connect=[router_endpoint])
    with (
        ZenohTransport(BusSettings(mode="router", listen=[router_endpoint], connect=[])),
        ZenohTransport(peer) as fusion_bus,
        ZenohTransport(peer) as client,
    ):
        node = FusionNode(FusionServiceSettings(robot_id=rid, bus=peer), fusion_bus)
        stop = threading.Event()
        worker = threading.Thread(target=run_steps, args=(node, stop), daemon=True)
        worker.start()
        try:
            sub = client.subscribe(keys.costmap(rid), capacity=4)
            frames, maps = client.publisher(keys.rgbd(rid)), client.publisher(keys.reliability(rid))
            k = D435_848x480
            depth = np.full(k.shape, 2.0, np.float32)  # a wall 2 m ahead of a level camera
            pose = np.array([[0, 0, 1, 0], [-1, 0, 0, 0], [0, -1, 0, 0.5], [0, 0, 0, 1]], dtype=np.float64)
            seq = [0]

            def publish_pair() -> Sample | None:
                h = Header(robot_id=rid, seq=seq[0], stamp_ns=time.time_ns())
                frames.put(codec.encode(RgbdFrame.from_metres(h, k, depth, pose)))
                maps.put(codec.encode(ReliabilityMap.quantise(h, np.ones(k.shape, np.float32), "ones", 0.3)))
                seq[0] += 1
                got = sub.recv(timeout_s=0.5)
                # the wall's cells cross T_on after a few frames (p: 0.5 -> 0.575 -> ... -> >= 0.7)
                if got is None:
                    return None
                cm = codec.decode(got.payload, Costmap)
                # a frame whose map came after the deadline is fused without it (validity_gating)
                return got if cm.method == "drm_rgf" and np.any(cm.costs == 254) else None

            sample = wait_for(publish_pair, 30.0, "a costmap with the wall from the fusion node")
        finally:
            stop.set()
            worker.join(timeout=10.0)
    cm = codec.decode(sample.payload, Costmap)
    path = tmp_path / "costmap.msgpack"
    path.write_bytes(sample.payload)
    assert NODE is not None
    out = subprocess.run(
        [NODE, str(JS / "decode_costmap.mjs"), str(path)], capture_output=True, text=True, timeout=30
    )
    assert out.returncode == 0, out.stderr
    js = json.loads(out.stdout)
    assert js["type"] == "Costmap" and js["robot_id"] == rid and js["seq"] == cm.header.seq
    assert js["schema_version"] == 1 and js["method"] == "drm_rgf" and js["fallback"] is False
    # the map that gated it: its own (a reused one would name another frame and a capture-time distance)
    assert js["gated"] is True and (js["reliability_seq"], js["reliability_offset_ms"]) == (
        cm.header.seq,
        cm.reliability_offset_ms,
    )
    assert cm.reliability_seq is not None
    assert js["shape"] == list(cm.shape) and js["resolution_m"] == cm.resolution_m
    assert js["origin_xy_m"] == list(cm.origin_xy_m)
    assert js["occupancy_dtype"] == "int8"
    assert js["occupancy_range"] == [int(cm.occupancy.min()), int(cm.occupancy.max())]
    assert js["lethal"] == int(np.count_nonzero(cm.costs == 254)) > 0  # the wall is in the map
    assert js["unknown"] == int(np.count_nonzero(cm.costs == 255))
    assert js["free"] == int(np.count_nonzero(cm.costs == 0)) > 0
