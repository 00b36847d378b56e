"""The reliability service's ``frame_stride`` end to end: real services over real Zenoh on loopback,
real ONNX Runtime, the monitor through real uvicorn. With stride 2 every other frame gets no map of its
own; fusion does not wait for one and gates it with the map of the frame before (its costmap says so)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from glareguard.bus import BusSettings
from glareguard.bus.zenoh_transport import ZenohTransport
from glareguard.launch.supervisor import Supervisor, UpOptions
from glareguard.schemas import codec, keys
from glareguard.schemas.messages import Costmap
from tests.integration.conftest import free_port, get_health, wait_for

RID = "stride"


def _counters(base: str, service: str) -> dict[str, Any]:
    return dict(get_health(base)[1].get("services", {}).get(service, {}).get("counters", {}))


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_stride_two_gates_every_frame_with_its_own_map_or_the_one_before(
    tmp_path: Path, model_path: Path
) -> None:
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
            "reliability": [f"model_path={model_path}", "frame_stride=2"],
            # 15 Hz puts a covered frame 67 ms after its map's frame. The sim source stamps a frame
            # when it publishes it, so on a loaded 2-core host a frame woken 34 ms late falls outside
            # the default 0.1 s: the bounds here are wide, this test is about which map gates which
            # frame (the bounds themselves are tested in tests/unit/fusion/test_slowdown_reuse.py)
            "fusion": ["reuse_max_age_s=0.5", "reuse_max_translation_m=0.5", "reuse_max_rotation_deg=30"],
        },
    )
    with Supervisor(opts), ZenohTransport(BusSettings(mode="peer", connect=[router])) as bus:
        wait_for(lambda: get_health(base)[0] == 200, 120.0, "/health 200 after start-up")
        sub = bus.subscribe(keys.costmap(RID), capacity=64)
        got: list[Costmap] = []

        def forty() -> bool:
            s = sub.recv(timeout_s=0.5)
            if s is not None:
                got.append(codec.decode(s.payload, Costmap))
            return len(got) >= 40

        wait_for(forty, 30.0, "40 costmaps")
        # both services count the covered frames on /health (heartbeats: twice a second)
        wait_for(
            lambda: (
                _counters(base, "reliability").get("frames_covered", 0) >= 15
                and _counters(base, "fusion").get("frames_covered", 0) >= 15
            ),
            5.0,
            "covered frames counted by reliability and fusion",
        )
        fusion = _counters(base, "fusion")
        assert fusion.get("frames_covered_beyond_reuse") == 0, fusion
    gated = [c for c in got if c.gated]
    assert len(gated) == len(got), [(c.header.seq, c.method) for c in got if not c.gated]
    own = [c for c in got if not c.reused_map]
    covered = [c for c in got if c.reused_map]
    # maps for every other frame: about half of the costmaps are gated by the previous frame's map
    assert 0.35 <= len(covered) / len(got) <= 0.65, (len(own), len(covered))
    assert all(c.reliability_seq == c.header.seq - 1 for c in covered)
    # the offset is the capture-stamp gap to the covering map's frame (whose own costmap we hold)
    stamp = {c.header.seq: c.header.stamp_ns for c in own}
    offsets = [
        (c.reliability_offset_ms, (c.header.stamp_ns - stamp[c.header.seq - 1]) / 1e6)
        for c in covered
        if c.header.seq - 1 in stamp
    ]
    assert len(offsets) >= len(covered) - 1, (len(offsets), len(covered))
    assert all(got_ms is not None and abs(got_ms - want_ms) < 1e-3 for got_ms, want_ms in offsets), offsets
    assert {c.reliability_seq % 2 for c in got} == {got[0].reliability_seq % 2}  # one parity computed
