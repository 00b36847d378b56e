"""Reliability node logic over the in-memory transport with a fake estimator."""

from __future__ import annotations

import itertools
import time
from typing import Any

import msgpack
import numpy as np
import pytest

from glareguard.bus import MemoryHub, MemoryTransport
from glareguard.schemas import codec, keys
from glareguard.schemas.messages import ReliabilityMap
from glareguard.services.reliability.node import ReliabilityNode
from glareguard.services.reliability.node_settings import ReliabilityServiceSettings
from tests.unit.services.fakes import RID, FakeEstimator, frame


def rig(
    frame_stride: int | str = 1, est: FakeEstimator | None = None, **kw: float
) -> tuple[ReliabilityNode, FakeEstimator, MemoryTransport, object]:
    hub = MemoryHub()
    est = est or FakeEstimator()
    settings = ReliabilityServiceSettings(robot_id=RID, warmup=False, frame_stride=frame_stride, **kw)
    node = ReliabilityNode(settings, MemoryTransport(hub), est)
    other = MemoryTransport(hub)
    out = other.subscribe(keys.reliability(RID), capacity=16)
    return node, est, other, out


def test_serves_a_frame_with_same_seq_model_and_timings() -> None:
    node, est, bus, out = rig()
    assert est.set_up and node.base.mode == "fake-drm"
    assert node.base.detail == f"model fake-drm sha256 {'ab' * 32}"
    bus.publisher(keys.rgbd(RID)).put(codec.encode(frame(3)))
    assert node.step(0.0) is True
    rm = codec.decode(out.recv(0.0).payload, ReliabilityMap)  # type: ignore[attr-defined]
    assert rm.header.seq == 3 and rm.model_id == "fake-drm" and rm.tau_r == 0.3
    assert int(rm.reliability[0, 0]) == 191  # round(0.75 * 255)
    assert {"reliability.infer", "reliability.transport"} <= set(rm.header.timings_ms)
    assert est.calls == [(True, False)]


def test_behind_it_serves_the_newest_and_counts_the_skipped() -> None:
    node, est, bus, out = rig()
    pub = bus.publisher(keys.rgbd(RID))
    pub.put(codec.encode(frame(0)))
    node.step(0.0)
    for seq in range(1, 6):  # five frames arrive while the node is busy
        pub.put(codec.encode(frame(seq)))
    assert node.step(0.0) is True
    assert node.step(0.0) is False  # nothing stale left to work through
    served = [codec.decode(s.payload, ReliabilityMap).header.seq for s in out.drain()]  # type: ignore[attr-defined]
    assert served == [0, 5]
    assert node.base.counters["frames_skipped"] == 4 and node.base.counters["frames_served"] == 2
    assert est.calls[-1] == (True, True)  # the temporal term uses the previous served frame


def test_frame_stride_computes_one_map_per_stride_that_covers_the_frames_between() -> None:
    node, est, bus, out = rig(frame_stride=3)
    pub = bus.publisher(keys.rgbd(RID))
    published = []
    for seq in range(8):
        pub.put(codec.encode(frame(seq, depth_m=1.0 + seq / 100)))
        published.append(node.step(0.0))
    maps = [codec.decode(s.payload, ReliabilityMap) for s in out.drain()]  # type: ignore[attr-defined]
    assert [(m.header.seq, m.covers_frames) for m in maps] == [(0, 3), (3, 3), (6, 3)]
    assert published == [True, False, False, True, False, False, True, False]
    c = node.base.counters
    assert (c["frames_served"], c["frames_covered"], c["frames_skipped"]) == (3, 5, 0)
    # the temporal input of a computed frame is the frame just before it, not the last computed one
    prev_m = [None if p is None else float(p.flat[0]) / 1000.0 for p in est.prevs]
    assert prev_m == [None, 1.02, 1.05]


def test_frame_stride_restarts_with_the_source() -> None:
    node, _est, bus, out = rig(frame_stride=2)
    pub = bus.publisher(keys.rgbd(RID))
    for seq in (10, 11, 0, 1, 2):  # the source restarted at 0: its first frame gets a map
        pub.put(codec.encode(frame(seq)))
        node.step(0.0)
    seqs = [codec.decode(s.payload, ReliabilityMap).header.seq for s in out.drain()]  # type: ignore[attr-defined]
    assert seqs == [10, 0, 2]


class SlowEstimator(FakeEstimator):
    """Takes at least 10 ms per map: a lower bound that no host can undercut."""

    def predict_wire(self, *args: Any, **kw: Any) -> Any:
        time.sleep(0.010)
        return super().predict_wire(*args, **kw)


@pytest.mark.parametrize(("budget", "stride"), [(50.0, 1), (0.05, 3)])
def test_auto_stride_follows_the_measured_map_time(budget: float, stride: int) -> None:
    # 30 Hz stamps and >= 10 ms per map: >= 0.3 core at stride 1, so a 0.05 budget needs the cap (3)
    node, _est, bus, out = rig("auto", SlowEstimator(), stride_budget_cores=budget, max_frame_stride=3)
    pub = bus.publisher(keys.rgbd(RID))
    for seq in range(12):
        pub.put(codec.encode(frame(seq, stamp_ns=1 + seq * 33_333_333)))
        node.step(0.0)
    maps = [codec.decode(s.payload, ReliabilityMap) for s in out.drain()]  # type: ignore[attr-defined]
    # the first map is timed before any stride is known; each later map keeps the previous one's promise
    assert all(b.header.seq - a.header.seq == a.covers_frames for a, b in itertools.pairwise(maps))
    assert maps[-1].covers_frames == stride and node.base.counters["frame_stride"] == stride


def test_bad_messages_are_counted_and_dropped() -> None:
    node, _, bus, out = rig()
    pub = bus.publisher(keys.rgbd(RID))
    body = codec.peek(codec.encode(frame(9)))
    body["header"]["schema_version"] = 99
    nan_depth = codec.peek(codec.encode(frame(10)))
    nan_depth["depth"] = {
        "dtype": "float32",
        "shape": [6, 8],
        "data": np.full(48, np.nan, np.float32).tobytes(),
    }
    for payload in (b"\x00\x01garbage", msgpack.packb(body), msgpack.packb(nan_depth), b"\xc1" * 10):
        pub.put(payload)
        assert node.step(0.0) is False
    assert node.base.counters["bad_messages"] == 4
    assert out.drain() == []  # type: ignore[attr-defined]
    pub.put(codec.encode(frame(11)))
    assert node.step(0.0) is True  # still running


def test_warm_up_runs_the_model_before_the_first_frame() -> None:
    hub = MemoryHub()
    est = FakeEstimator()
    ReliabilityNode(ReliabilityServiceSettings(robot_id=RID), MemoryTransport(hub), est)
    # uint16 and float32 depth, each without and with a previous frame
    assert est.set_up and est.calls == [(True, False), (True, True)] * 2


def test_threads_zero_follows_the_cores_this_process_may_use() -> None:
    import os

    cores = len(os.sched_getaffinity(0))
    assert ReliabilityServiceSettings().inference_threads() == 1  # the default
    assert ReliabilityServiceSettings(threads=0).inference_threads() == max(1, min(4, cores))
    assert ReliabilityServiceSettings(threads=3).inference_threads() == 3
