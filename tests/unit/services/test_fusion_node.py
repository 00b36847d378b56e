"""Fusion node logic (pairing by seq, a costmap per frame, fallback, queryable, bad input) with a fake
engine. The pairing rules themselves are tested in tests/unit/fusion/test_pairing.py."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from glareguard.bus import MemoryHub, MemoryTransport
from glareguard.schemas import codec, keys
from glareguard.schemas.messages import Costmap, Heartbeat, SlowdownTrigger
from glareguard.services.fusion.node import FusionNode
from glareguard.services.fusion.node_settings import FusionServiceSettings
from tests.unit.services.fakes import RID, FakeEngine, frame, rmap


class Rig:
    def __init__(self, **overrides: Any) -> None:
        hub = MemoryHub()
        self.engine = FakeEngine()
        overrides.setdefault("warmup", False)  # nothing to compile in the fake engine
        settings = FusionServiceSettings(robot_id=RID, **overrides)
        self.node = FusionNode(settings, MemoryTransport(hub), lambda s, k: self.engine)
        self.bus = MemoryTransport(hub)
        self.costmaps = self.bus.subscribe(keys.costmap(RID), capacity=64)
        self.slow = self.bus.subscribe(keys.slowdown(RID), capacity=64)
        self.status = self.bus.subscribe(keys.status(RID, "fusion"), capacity=64)
        self.frames = self.bus.publisher(keys.rgbd(RID))
        self.maps = self.bus.publisher(keys.reliability(RID))

    def out(self) -> list[Costmap]:
        return [codec.decode(s.payload, Costmap) for s in self.costmaps.drain()]

    def feed_frames_until_fallback(self, first_seq: int = 100) -> None:
        seq = [first_seq]

        def fed() -> bool:
            self.frames.put(codec.encode(frame(seq[0])))
            seq[0] += 1
            return self.node.fallback

        self.run_until(fed)

    def run_until(self, pred: Any, timeout_s: float = 3.0) -> None:
        deadline = time.monotonic() + timeout_s
        while not pred():
            if time.monotonic() > deadline:
                pytest.fail("condition not reached")
            self.node.step(0.01)


def test_joins_frame_and_map_by_seq_in_either_order() -> None:
    rig = Rig()
    rig.frames.put(codec.encode(frame(1)))
    rig.maps.put(codec.encode(rmap(1, 0.8)))
    rig.maps.put(codec.encode(rmap(2, 0.2)))  # map first this time
    rig.node.step(0.0)
    rig.frames.put(codec.encode(frame(2)))
    rig.node.step(0.0)
    out = rig.out()
    assert [c.header.seq for c in out] == [1, 2]
    assert rig.engine.updates == pytest.approx([204 / 255, 51 / 255])
    assert out[0].costs[0, 0] == 254 and out[0].occupancy[0, 0] == 100 and out[0].method == "drm_rgf"
    assert out[1].costs[0, 0] == 0 and not out[1].fallback
    assert {"fusion.update", "fusion.join_wait", "reliability.infer"} <= set(out[0].header.timings_ms)


def test_overload_fuse_fuses_skipped_frames_ungated_and_counts_them() -> None:
    rig = Rig(overload="fuse")
    for seq in (1, 2, 3):
        rig.frames.put(codec.encode(frame(seq)))
    rig.maps.put(codec.encode(rmap(3, 0.2)))
    rig.node.step(0.0)
    out = rig.out()
    # a costmap for every frame, in order; 1 and 2 through the no-reliability path (R = 1)
    assert [(c.header.seq, c.method, c.gated, c.fallback) for c in out] == [
        (1, "validity_gating", False, False),
        (2, "validity_gating", False, False),
        (3, "drm_rgf", True, False),
    ]
    assert rig.engine.updates == pytest.approx([1.0, 1.0, 51 / 255])
    assert rig.engine.ungated == [True, True, False]  # counted as fully unreliable by the engine
    assert "reliability.infer" not in out[0].header.timings_ms
    c = rig.node.base.counters
    assert (c["frames_without_reliability"], c["frames_reliability_skipped"], c["costmaps_out"]) == (2, 2, 3)
    assert c["frames_ungated"] == 2 and c["fallback_frames"] == 0 and not rig.node.fallback
    assert rig.node.base.state == "ok"  # a frame without its map is not the fallback mode
    # 2 of 3 costmaps in the window were ungated: the slow-down says so
    trig = codec.decode(rig.slow.drain()[-1].payload, SlowdownTrigger)
    assert (trig.active, trig.reason) == (True, "ungated_frames")
    assert trig.ungated_share == pytest.approx(2 / 3)


@pytest.mark.parametrize("overload", ["drop", "reuse", "fuse"])
def test_covered_frames_are_gated_by_the_covering_map_at_once_within_the_reuse_bounds(overload: str) -> None:
    rig = Rig(overload=overload, join_wait_s=5.0, join_wait_min_s=5.0)  # nothing may go by deadline
    t0 = time.time_ns()
    rig.frames.put(codec.encode(frame(1, stamp_ns=t0)))
    rig.maps.put(codec.encode(rmap(1, 0.8, stamp_ns=t0, covers=3)))
    rig.node.step(0.0)
    # 2 and 3 are covered; 3 is 0.5 s after the map's frame (beyond reuse_max_age_s): overload policy
    rig.frames.put(codec.encode(frame(2, stamp_ns=t0 + 33_000_000)))
    rig.frames.put(codec.encode(frame(3, stamp_ns=t0 + 500_000_000)))
    rig.node.step(0.0)
    out = rig.out()
    beyond = {"drop": [], "reuse": [], "fuse": [(3, "validity_gating", False, False)]}[overload]
    assert [(c.header.seq, c.method, c.gated, c.reused_map) for c in out] == [
        (1, "drm_rgf", True, False),
        (2, "drm_rgf", True, True),
        *beyond,
    ]
    assert out[1].reliability_seq == 1 and out[1].reliability_offset_ms == pytest.approx(33.0)
    c = rig.node.base.counters
    assert (c["frames_covered"], c["frames_covered_beyond_reuse"], c["frames_reused_map"]) == (1, 1, 0)
    assert c["frames_without_reliability"] == 1  # only the one beyond the bounds


def test_overload_drop_fuses_only_frames_with_their_map() -> None:
    rig = Rig(overload="drop")
    for seq in (1, 2, 3):
        rig.frames.put(codec.encode(frame(seq)))
    rig.maps.put(codec.encode(rmap(3, 0.2)))
    rig.node.step(0.0)
    assert [(c.header.seq, c.method, c.gated) for c in rig.out()] == [(3, "drm_rgf", True)]
    c = rig.node.base.counters
    assert (c["frames_without_reliability"], c["frames_not_fused"], c["frames_ungated"]) == (2, 2, 0)
    trig = codec.decode(rig.slow.drain()[-1].payload, SlowdownTrigger)
    assert (trig.active, trig.ungated_share) == (False, 0.0)


def test_overload_reuse_takes_the_newest_map_within_its_bounds() -> None:
    rig = Rig()  # overload: reuse is the default
    assert rig.node.settings.overload == "reuse"
    t0 = time.time_ns()
    rig.frames.put(codec.encode(frame(1, stamp_ns=t0)))
    rig.maps.put(codec.encode(rmap(1, 0.8, stamp_ns=t0)))
    rig.node.step(0.0)
    # 2 is 33 ms after the map's frame: reused; 3 is 0.5 s after it: too old, not fused
    rig.frames.put(codec.encode(frame(2, stamp_ns=t0 + 33_000_000)))
    rig.frames.put(codec.encode(frame(3, stamp_ns=t0 + 500_000_000)))
    rig.frames.put(codec.encode(frame(4, stamp_ns=t0 + 533_000_000)))
    rig.maps.put(codec.encode(rmap(4, 0.2, stamp_ns=t0 + 533_000_000)))
    rig.node.step(0.0)
    out = rig.out()
    assert [(c.header.seq, c.method, c.gated) for c in out] == [
        (1, "drm_rgf", True),
        (2, "drm_rgf", True),
        (4, "drm_rgf", True),
    ]
    assert rig.engine.updates == pytest.approx([204 / 255, 204 / 255, 51 / 255])
    c = rig.node.base.counters
    assert (c["frames_reused_map"], c["frames_not_fused"], c["frames_ungated"]) == (1, 1, 0)
    assert out[0].robot_pose == (0.0, 0.0, 0.0)
    # each costmap names the map that gated it: 2 says it was frame 1's, 33 ms apart
    assert [(c.reliability_seq, c.reliability_offset_ms) for c in out] == [(1, 0.0), (1, 33.0), (4, 0.0)]


def test_costmaps_without_a_map_name_none() -> None:
    rig = Rig(overload="fuse")
    rig.frames.put(codec.encode(frame(1)))
    rig.frames.put(codec.encode(frame(2)))
    rig.maps.put(codec.encode(rmap(2)))
    rig.node.step(0.0)
    out = rig.out()
    assert [(c.gated, c.reliability_seq, c.reliability_offset_ms) for c in out] == [
        (False, None, None),
        (True, 2, 0.0),
    ]


def test_a_frame_whose_map_is_late_is_fused_at_its_deadline_and_the_map_counted() -> None:
    rig = Rig(join_wait_s=0.05, overload="fuse")
    rig.frames.put(codec.encode(frame(4)))
    rig.maps.put(codec.encode(rmap(4)))  # reliability is alive
    rig.node.step(0.0)
    rig.frames.put(codec.encode(frame(5)))
    t0 = time.monotonic()
    rig.run_until(lambda: rig.node.base.counters["frames_reliability_late"] == 1)
    waited = time.monotonic() - t0
    assert 0.04 <= waited < 1.0  # its deadline, not the fallback timeout
    assert [(c.header.seq, c.method) for c in rig.out()] == [(4, "drm_rgf"), (5, "validity_gating")]
    rig.maps.put(codec.encode(rmap(5)))  # the map arrives after its frame was fused
    rig.frames.put(codec.encode(frame(6)))
    rig.maps.put(codec.encode(rmap(6)))
    rig.run_until(lambda: rig.node.base.counters["costmaps_out"] == 3)
    assert rig.node.base.counters["maps_late"] == 1 and not rig.node.fallback
    assert [(c.header.seq, c.method) for c in rig.out()] == [(6, "drm_rgf")]


def test_the_deadline_follows_the_source_rate() -> None:
    rig = Rig(join_wait_s=1.0, join_wait_periods=2.0, join_wait_min_s=0.01, overload="fuse")
    t0 = time.time_ns()
    rig.maps.put(codec.encode(rmap(0)))
    for seq in (1, 2, 3):  # stamps 20 ms apart: a 50 Hz source, a 40 ms deadline
        rig.frames.put(codec.encode(frame(seq, stamp_ns=t0 + seq * 20_000_000)))
    rig.node.step(0.0)
    assert rig.node.pairing.deadline_s == pytest.approx(0.04)
    start = time.monotonic()
    rig.run_until(lambda: rig.node.base.counters["costmaps_out"] == 3)
    assert time.monotonic() - start < 0.5  # far below join_wait_s = 1 s
    assert rig.node.base.counters["frames_reliability_late"] == 3


def test_the_deadline_follows_the_reliability_latency_setting() -> None:
    # The setting used to stop at the node: every camera's pairing ran with factor 0, so on a slow host
    # the deadline stayed at 2 frame periods, below the reliability stage's latency, and most frames were
    # fused with another frame's map.
    assert Rig().node.pairing.latency_factor == 1.5
    assert Rig(join_wait_latency_factor=2.5).node.pairing.latency_factor == 2.5
    assert Rig(join_wait_latency_factor=0.0).node.pairing.latency_factor == 0.0


def test_fallback_when_maps_stop_and_recovery_when_they_return() -> None:
    rig = Rig(reliability_timeout_s=0.2, join_wait_s=0.05, overload="fuse", gate_window_s=0.2)
    rig.frames.put(codec.encode(frame(1)))
    rig.maps.put(codec.encode(rmap(1)))
    rig.node.step(0.0)
    assert [c.fallback for c in rig.out()] == [False]
    rig.feed_frames_until_fallback()  # frames keep coming, maps do not
    rig.node.step(0.0)  # frames still pending when the timeout hit are fused in fallback
    out = rig.out()
    # before the timeout each frame was fused without reliability at its deadline, then in fallback
    assert all(c.method == "validity_gating" for c in out)
    assert out[0].fallback is False and out[-1].fallback is True
    c = rig.node.base.counters
    assert c["costmaps_out"] == c["frames_in"]  # none lost
    assert c["frames_without_reliability"] == c["frames_reliability_late"] + c["fallback_frames"]
    assert c["frames_without_reliability"] == c["costmaps_out"] - 1 and c["fallback_frames"] >= 1
    rig.frames.put(codec.encode(frame(2000)))
    rig.node.step(0.0)
    out = rig.out()
    assert [(c.header.seq, c.fallback, c.method, c.gated) for c in out] == [
        (2000, True, "validity_gating", False)
    ]
    assert rig.engine.updates[-1] == 1.0  # R = 1 on every pixel: validity gating
    beats = [codec.decode(s.payload, Heartbeat) for s in rig.status.drain()]
    assert beats[-1].state == "fallback" and "validity gating" in beats[-1].detail
    trig = [codec.decode(s.payload, SlowdownTrigger) for s in rig.slow.drain()]
    assert (trig[-1].active, trig[-1].reason) == (True, "reliability_stale")
    # reliability returns
    rig.frames.put(codec.encode(frame(2001)))
    rig.maps.put(codec.encode(rmap(2001)))
    rig.node.step(0.0)
    assert not rig.node.fallback
    assert [(c.header.seq, c.fallback) for c in rig.out()] == [(2001, False)]
    trig = [codec.decode(s.payload, SlowdownTrigger) for s in rig.slow.drain()]
    # the ungated costmaps of the last gate_window_s keep the slow-down on until they age out
    assert (trig[-1].active, trig[-1].reason) == (True, "ungated_frames")
    seq = [2002]

    def gated_frame() -> bool:
        rig.frames.put(codec.encode(frame(seq[0])))
        rig.maps.put(codec.encode(rmap(seq[0])))
        seq[0] += 1
        rig.node.step(0.01)
        last = [codec.decode(s.payload, SlowdownTrigger) for s in rig.slow.drain()]
        return bool(last) and (last[-1].active, last[-1].reason) == (False, "clear")

    rig.run_until(gated_frame)
    assert codec.decode(rig.status.drain()[-1].payload, Heartbeat).state == "ok"
    assert rig.node.base.counters["fallback_entered"] == 1


def test_degraded_snapshot_turns_the_slowdown_on() -> None:
    rig = Rig()
    rig.engine.degraded = True
    rig.frames.put(codec.encode(frame(1)))
    rig.maps.put(codec.encode(rmap(1, 0.1)))
    rig.node.step(0.0)
    trig = codec.decode(rig.slow.drain()[-1].payload, SlowdownTrigger)
    assert (trig.active, trig.reason, trig.ratio) == (True, "low_reliability", 0.6)
    assert rig.out()[0].degraded is True


def test_late_joiner_queries_the_latest_costmap_and_slowdown() -> None:
    rig = Rig()
    assert rig.bus.query(keys.costmap(RID)) == []
    for seq in (1, 2):
        rig.frames.put(codec.encode(frame(seq)))
        rig.maps.put(codec.encode(rmap(seq)))
        rig.node.step(0.0)
    replies = rig.bus.query(keys.costmap(RID))
    assert [codec.decode(r.payload, Costmap).header.seq for r in replies] == [2]
    assert codec.decode(rig.bus.query(keys.slowdown(RID))[0].payload, SlowdownTrigger).active is False


def test_bad_messages_leave_the_costmap_untouched() -> None:
    rig = Rig()
    rig.frames.put(codec.encode(frame(1)))
    rig.maps.put(codec.encode(rmap(1)))
    rig.node.step(0.0)
    before = rig.bus.query(keys.costmap(RID))[0].payload
    rig.out()
    rig.frames.put(b"garbage")
    rig.maps.put(b"\x93\x01\x02")
    big = codec.encode(frame(2))
    rig.node.base.max_bytes = len(big) - 1  # oversized from here on
    rig.frames.put(big)
    rig.node.step(0.0)
    rig.node.base.max_bytes = codec.DEFAULT_MAX_BYTES
    rig.engine.fail_next = True  # the core rejects a frame (e.g. wrong shape)
    rig.frames.put(codec.encode(frame(3)))
    rig.maps.put(codec.encode(rmap(3)))
    rig.node.step(0.0)
    assert rig.node.base.counters["bad_messages"] == 4
    assert rig.out() == [] and rig.bus.query(keys.costmap(RID))[0].payload == before
    rig.frames.put(codec.encode(frame(4)))
    rig.maps.put(codec.encode(rmap(4)))
    rig.node.step(0.0)
    assert [c.header.seq for c in rig.out()] == [4]


def test_no_fallback_while_no_frames_arrive() -> None:
    rig = Rig(reliability_timeout_s=0.1)
    deadline = time.monotonic() + 0.3
    while time.monotonic() < deadline:
        rig.node.step(0.02)
    assert not rig.node.fallback  # nothing to fuse: not a reliability problem
    rig.feed_frames_until_fallback()
    assert rig.node.fallback


def test_a_method_without_maps_never_waits_and_is_labelled_by_its_name() -> None:
    rig = Rig(method="spatial_median", reliability_timeout_s=0.1)
    rig.frames.put(codec.encode(frame(1)))
    rig.node.step(0.0)
    assert [(c.method, c.gated) for c in rig.out()] == [("spatial_median", True)]
    deadline = time.monotonic() + 0.3
    seq = 2
    while time.monotonic() < deadline:  # frames without any map: not a fallback for a baseline
        rig.frames.put(codec.encode(frame(seq)))
        seq += 1
        rig.node.step(0.01)
    assert not rig.node.fallback
    assert {(c.method, c.gated, c.fallback) for c in rig.out()} == {("spatial_median", True, False)}


def test_lossless_pairing_waits_for_the_map_until_the_reliability_timeout() -> None:
    rig = Rig(pairing="lossless", reliability_timeout_s=0.5, join_wait_s=0.01, join_wait_min_s=0.01)
    rig.frames.put(codec.encode(frame(1)))
    rig.maps.put(codec.encode(rmap(1)))
    rig.node.step(0.0)
    rig.frames.put(codec.encode(frame(2)))
    t0 = time.monotonic()
    while time.monotonic() - t0 < 0.2:  # far past the live deadline (10 ms): still waiting
        rig.node.step(0.01)
    assert [c.header.seq for c in rig.out()] == [1]
    rig.maps.put(codec.encode(rmap(2)))
    rig.run_until(lambda: rig.node.base.counters["costmaps_out"] == 2)
    assert [(c.header.seq, c.gated) for c in rig.out()] == [(2, True)]
    assert rig.node.base.counters["frames_without_reliability"] == 0


def test_warm_up_compiles_the_real_engine_before_the_first_frame() -> None:
    from glareguard.services.fusion.node import default_engine, warm_up

    settings = FusionServiceSettings(robot_id=RID)
    t0 = time.perf_counter()
    warm_up(default_engine, settings)  # compiles or loads the numba kernels
    first = time.perf_counter() - t0
    t1 = time.perf_counter()
    warm_up(default_engine, settings)
    assert time.perf_counter() - t1 < max(0.5, first)  # nothing left to compile the second time


WARMED = """
from pathlib import Path
from glareguard.services.fusion import degraded, inflation, kernels, panes
from glareguard.services.fusion.node import default_engine, warm_up
from glareguard.services.fusion.node_settings import FusionServiceSettings
from glareguard.settings import load_settings
settings = load_settings(FusionServiceSettings, Path("deploy/fusion.yaml"))
assert settings.fusion.panes.enabled
warm_up(default_engine, settings)
cold = [f.__name__ for f in (kernels.rgf_frame_kernel, panes._find_runs, panes._fill_runs,
        inflation._stamp, degraded._path_kernel) if not f.signatures]
assert not cold, cold
"""


def test_warm_up_compiles_every_kernel_a_shipped_frame_needs() -> None:
    # a fresh interpreter: in this one other tests have compiled the kernels already
    root = Path(__file__).resolve().parents[3]
    proc = subprocess.run(
        [sys.executable, "-c", WARMED], cwd=root, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-2000:]


def test_the_runtime_loop_steps_heartbeats_and_announces_the_stop() -> None:
    import threading

    from glareguard.bus.service import run_steps

    rig = Rig()
    stop = threading.Event()
    worker = threading.Thread(target=run_steps, args=(rig.node, stop, 0.01))
    worker.start()
    rig.frames.put(codec.encode(frame(1)))
    rig.maps.put(codec.encode(rmap(1)))
    deadline = time.monotonic() + 5.0  # the worker steps the node; this thread only watches
    while rig.node.base.counters["costmaps_out"] < 1 and time.monotonic() < deadline:
        time.sleep(0.01)  # polling interval of a deadline loop
    assert rig.node.base.counters["costmaps_out"] == 1
    stop.set()
    worker.join(5.0)
    assert not worker.is_alive()
    beats = [codec.decode(s.payload, Heartbeat) for s in rig.status.drain()]
    assert beats[-1].state == "stopping"
