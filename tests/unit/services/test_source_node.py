"""Source node pacing and sequence numbers; the recording and RealSense providers."""

from __future__ import annotations

import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from glareguard.bus import MemoryTransport
from glareguard.errors import ServiceError
from glareguard.schemas import codec, keys
from glareguard.schemas.messages import RgbdFrame
from glareguard.services.source.frames import RealSenseProvider, RecordingProvider, SourceFrame
from glareguard.services.source.node import SourceNode
from glareguard.services.source.settings import RealSenseSettings, RecordingSourceSettings, SourceSettings
from tests.unit.services.fakes import RID, K

REAL = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "real" / "cleargrasp-d435"


class Counting:
    intrinsics = K

    def __init__(self, n: int | None = None) -> None:
        self.n = n
        self.i = 0

    def next(self) -> SourceFrame | None:
        if self.n is not None and self.i >= self.n:
            return None
        self.i += 1
        return SourceFrame(
            np.full(K.shape, 0.5 * self.i, np.float32), np.eye(4), np.zeros((*K.shape, 3), np.uint8)
        )

    def close(self) -> None:
        pass


def test_publishes_max_frames_at_the_rate_with_increasing_seq() -> None:
    bus = MemoryTransport()
    out = bus.subscribe(keys.rgbd(RID), capacity=100)
    node = SourceNode(SourceSettings(robot_id=RID, rate_hz=100.0, max_frames=10), bus, Counting())
    t0 = time.monotonic()
    assert node.run(threading.Event()) == 10
    elapsed = time.monotonic() - t0
    frames = [codec.decode(s.payload, RgbdFrame) for s in out.drain()]
    assert [f.header.seq for f in frames] == list(range(10))
    assert 0.085 <= elapsed < 1.0  # 10 frames at 100 Hz: 9 periods of 10 ms
    assert frames[3].depth_m()[0, 0] == pytest.approx(2.0)
    assert all(f.header.stamp_ns > 0 and f.rgb is not None for f in frames)


def test_end_of_input_and_stop_event() -> None:
    bus = MemoryTransport()
    node = SourceNode(SourceSettings(robot_id=RID, rate_hz=1000.0, include_rgb=False), bus, Counting(n=3))
    assert node.run(threading.Event()) == 3 and node.base.detail == "end of input: 3 frames published"
    stop = threading.Event()
    stop.set()
    assert SourceNode(SourceSettings(robot_id=RID), bus, Counting()).run(stop) == 0


@pytest.mark.skipif(not REAL.is_dir(), reason="shared real D435 frames not present")
def test_recording_provider_reads_the_real_d435_frames_and_loops() -> None:
    prov = RecordingProvider(RecordingSourceSettings(path=REAL, realtime=False, loop=True))
    assert prov.intrinsics.width == 1280 and prov.intrinsics.fx == 921.0
    frames = [prov.next() for _ in range(5)]
    assert all(f is not None for f in frames)
    first, fifth = frames[0], frames[4]
    assert first is not None and fifth is not None
    assert first.depth_m.shape == (720, 1280) and first.rgb is not None
    np.testing.assert_array_equal(first.depth_m, fifth.depth_m)  # looped back to frame 0
    assert fifth.media_time_s is not None and first.media_time_s is not None
    assert fifth.media_time_s > first.media_time_s  # time keeps increasing across the loop
    once = RecordingProvider(RecordingSourceSettings(path=REAL, loop=False))
    assert [once.next() is None for _ in range(5)] == [False] * 4 + [True]


def test_recording_needs_a_path_and_realsense_needs_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(ServiceError, match="recording.path"):
        RecordingProvider(RecordingSourceSettings())
    monkeypatch.setitem(sys.modules, "pyrealsense2", None)  # import fails as if not installed
    with pytest.raises(ServiceError, match="realsense. extra of glareguard"):
        RealSenseProvider(RealSenseSettings())


def test_lossless_flow_keeps_at_most_the_window_ahead_of_the_costmaps() -> None:
    from glareguard.schemas.messages import Costmap

    hub_bus = MemoryTransport()
    frames = hub_bus.subscribe(keys.rgbd(RID), capacity=100)
    settings = SourceSettings(
        robot_id=RID, include_rgb=False, flow="lossless", flow_window=2, flow_timeout_s=5.0
    )
    node = SourceNode(settings, hub_bus, Counting(n=6))
    result: list[int] = []
    runner = threading.Thread(target=lambda: result.append(node.run(threading.Event())))
    runner.start()
    acks = hub_bus.publisher(keys.costmap(RID))
    seen: list[int] = []
    deadline = time.monotonic() + 10.0
    while len(seen) < 6 and time.monotonic() < deadline:
        sample = frames.recv(0.5)
        if sample is None:
            continue
        f = codec.decode(sample.payload, RgbdFrame)
        # never more than flow_window frames ahead of the newest costmap (acked = seen[-1] - 1 here)
        assert f.header.seq - (seen[-1] if seen else -1) <= 2
        seen.append(f.header.seq)
        cm = Costmap(
            header=f.header,
            resolution_m=0.05,
            origin_xy_m=(0.0, 0.0),
            occupancy=np.zeros((2, 2), np.int8),
            costs=np.zeros((2, 2), np.uint8),
            method="drm_rgf",
            low_reliability_ratio=0.0,
            degraded=False,
        )
        acks.put(codec.encode(cm))
    runner.join(10.0)
    assert seen == list(range(6)) and result == [6]
    c = node.base.counters
    assert (c["costmaps_seen"], c["frames_unacknowledged"]) == (6, 0)
    assert node.base.detail == "end of input: 6 frames published, 6 costmaps seen, 0 without one"


def test_lossless_flow_goes_on_after_the_timeout_and_counts_it() -> None:
    bus = MemoryTransport()
    settings = SourceSettings(
        robot_id=RID, include_rgb=False, flow="lossless", flow_window=1, flow_timeout_s=0.05
    )
    node = SourceNode(settings, bus, Counting(n=3))
    assert node.run(threading.Event()) == 3  # nobody acknowledges: each wait times out
    assert node.base.counters["frames_unacknowledged"] >= 2
