"""The source service: publishes RGB-D frames (sim, recording or RealSense) at a steady rate.

Each frame gets the next sequence number and its capture stamp (host wall clock, ns), which every later
stage carries so the monitor can measure capture -> costmap latency end to end.

``flow: lossless`` (what ``glareguard up --source`` uses for replays): the source watches the costmap
key and keeps at most ``flow_window`` frames ahead of the newest costmap, so the pace is the slowest
stage's and no newest-wins buffer ever overwrites an unprocessed frame. At the end of the input it
waits for the last costmap, then stops with a summary.
"""

from __future__ import annotations

import threading
import time

from glareguard.bus.service import ServiceBase
from glareguard.bus.transport import Transport
from glareguard.schemas import codec, keys
from glareguard.schemas.messages import Costmap, RgbdFrame
from glareguard.services.source.frames import FrameProvider, SourceFrame
from glareguard.services.source.settings import SourceSettings


class SourceNode:
    def __init__(self, settings: SourceSettings, transport: Transport, provider: FrameProvider) -> None:
        self.settings = settings
        self.provider = provider
        self.base = ServiceBase(
            transport, settings.robot_id, "source", settings.heartbeat_period_s, settings.max_message_bytes
        )
        self._pub = transport.publisher(keys.rgbd(settings.robot_id))
        self._acks = (
            transport.subscribe(keys.costmap(settings.robot_id), capacity=64)
            if settings.flow == "lossless"
            else None
        )
        self.acked = -1  # newest seq with a costmap (lossless flow)
        self.seq = 0  # frames published, all cameras together (the flow window counts these)
        self._cam_seq: dict[str, int] = {}  # each camera's own sequence numbers (the wire's seq)
        for name in ("frames_out", "late_frames", "frames_unacknowledged", "costmaps_seen"):
            self.base.counters[name] = 0
        self.base.mode = settings.kind
        self.base.state = "ok"
        self.base.heartbeat(force=True)

    def publish(self, frame: SourceFrame) -> None:
        stamp = time.time_ns() if frame.stamp_ns is None else frame.stamp_ns
        seq = self._cam_seq.get(frame.camera_id, 0)
        self._cam_seq[frame.camera_id] = seq + 1
        header = self.base.header(seq, stamp)
        rgb = frame.rgb if self.settings.include_rgb else None
        k = self.provider.intrinsics if frame.intrinsics is None else frame.intrinsics
        if frame.depth_units is not None:
            msg = RgbdFrame.from_units(
                header, k, frame.depth_units, frame.T_world_camera, rgb, frame.camera_id
            )
        else:
            msg = RgbdFrame.from_metres(header, k, frame.depth_m, frame.T_world_camera, rgb, frame.camera_id)
        # the encode cost counts against this frame's latency: the stamp stays the capture time
        self._pub.put(codec.encode(msg, self.settings.max_message_bytes))
        self.base.counters["frames_out"] += 1
        self.seq += 1

    def _take_acks(self, timeout_s: float) -> None:
        assert self._acks is not None
        first = self._acks.recv(timeout_s)
        for sample in ([first] if first else []) + self._acks.drain():
            cm = self.base.decode(sample, Costmap)
            if cm is not None:
                self.base.count("costmaps_seen")
                self.acked = max(self.acked, cm.header.seq)

    def wait_for_room(self, stop: threading.Event, upto_seq: int) -> bool:
        """Lossless flow: wait until the costmap of ``upto_seq`` arrived (or the flow timeout passed,
        counted); False when stopped meanwhile."""
        if self._acks is None or upto_seq < 0:
            return not stop.is_set()
        deadline = time.monotonic() + self.settings.flow_timeout_s
        while self.acked < upto_seq:
            if stop.is_set():
                return False
            if time.monotonic() > deadline:
                self.base.count("frames_unacknowledged", upto_seq - self.acked)
                self.base.log.warning(
                    "no costmap for frame %d after %.1f s: going on", upto_seq, self.settings.flow_timeout_s
                )
                self.acked = upto_seq
                break
            self._take_acks(0.05)
            self.base.heartbeat()
        return True

    def run(self, stop: threading.Event) -> int:
        """Publish until ``stop``, the end of the input or ``max_frames``; the number published."""
        period = 1.0 / self.settings.rate_hz
        # a rig hands out one instant's frames back to back: they share one period
        per_instant = max(1, int(getattr(self.provider, "cameras_per_instant", 1)))
        start = time.monotonic()
        media_start: float | None = None
        n = 0
        # a live input (source kind ros) hands frames out as they arrive: None means "not yet"
        live = bool(getattr(self.provider, "live", False))
        while not stop.is_set():
            if self.settings.max_frames is not None and n >= self.settings.max_frames:
                break
            if not self.wait_for_room(stop, self.seq - self.settings.flow_window):
                break
            frame = self.provider.next()
            if frame is None and live:
                self._live_counters()  # nothing ready yet: a live input has no end
                self.base.heartbeat()
                continue
            if frame is None:
                self.wait_for_room(stop, self.seq - 1)
                c = self.base.counters
                self.base.detail = (
                    f"end of input: {c['frames_out']} frames published, {c['costmaps_seen']} costmaps "
                    f"seen, {c['frames_unacknowledged']} without one"
                    if self._acks is not None
                    else f"end of input: {c['frames_out']} frames published"
                )
                self.base.log.info("%s", self.base.detail)
                break
            if self._acks is not None or live:
                due = time.monotonic()  # lossless: the consumers set the pace; live: the camera does
            elif frame.media_time_s is not None:
                if not self.settings.recording.realtime:
                    due = time.monotonic()
                else:
                    media_start = frame.media_time_s if media_start is None else media_start
                    due = start + (frame.media_time_s - media_start)
            else:
                due = start + (n // per_instant) * period
            wait = due - time.monotonic()
            if wait > 0:
                if stop.wait(wait):  # pacing; wakes at once on stop
                    break
            elif wait < -period and self._acks is None:
                self.base.count("late_frames")
                start += -wait - period  # do not burst to catch up: stay on a fresh schedule
            self.publish(frame)
            n += 1
            if live:
                self._live_counters()
            self.base.heartbeat()
        self.base.stopping()
        return n

    def _live_counters(self) -> None:
        """A live input's own counts (TF late or missing, clock jumps, camera restarts) and its latest
        problem go into the heartbeat, where the monitor and `glareguard up` show them."""
        counters: dict[str, int] = getattr(self.provider, "counters", {})
        self.base.counters.update(counters)
        problem = str(getattr(getattr(self.provider, "sync", None), "last_problem", ""))
        if problem:
            self.base.detail = problem

    def close(self) -> None:
        self.provider.close()


def build(settings: SourceSettings, transport: Transport) -> SourceNode:
    """The service runtime's entry: open the frame provider (its errors name the input) and the node."""
    from glareguard.services.source.frames import make_provider

    provider = make_provider(settings)
    try:
        return SourceNode(settings, transport, provider)
    except BaseException:
        provider.close()
        raise
