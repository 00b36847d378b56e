"""The source service: publishes RGB-D frames (sim, recording or RealSense) at a steady rate.

Each frame gets the next sequence number and its capture stamp (host wall clock, ns), which every later
stage carries so the monitor can measure capture -> costmap latency end to end.
"""

from __future__ import annotations

import threading
import time

from glareguard.bus.service import ServiceBase
from glareguard.bus.transport import Transport
from schemas import codec, keys
from schemas.messages import RgbdFrame
from services.source.frames import FrameProvider, SourceFrame
from services.source.settings import SourceSettings


class SourceNode:
    def __init__(self, settings: SourceSettings, transport: Transport, provider: FrameProvider) -> None:
        self.settings = settings
        self.provider = provider
        self.base = ServiceBase(
            transport, settings.robot_id, "source", settings.heartbeat_period_s, settings.max_message_bytes
        )
        self._pub = transport.publisher(keys.rgbd(settings.robot_id))
        self.seq = 0
        for name in ("frames_out", "late_frames"):
            self.base.counters[name] = 0
        self.base.mode = settings.kind
        self.base.state = "ok"
        self.base.heartbeat(force=True)

    def publish(self, frame: SourceFrame) -> None:
        stamp = time.time_ns()
        header = self.base.header(self.seq, stamp)
        msg = RgbdFrame.from_metres(
            header,
            self.provider.intrinsics,
            frame.depth_m,
            frame.T_world_camera,
            frame.rgb if self.settings.include_rgb else None,
        )
        # the encode cost counts against this frame's latency: the stamp stays the capture time
        self._pub.put(codec.encode(msg, self.settings.max_message_bytes))
        self.base.counters["frames_out"] += 1
        self.seq += 1

    def run(self, stop: threading.Event) -> int:
        """Publish until ``stop``, the end of the input or ``max_frames``; the number published."""
        period = 1.0 / self.settings.rate_hz
        start = time.monotonic()
        media_start: float | None = None
        n = 0
        while not stop.is_set():
            if self.settings.max_frames is not None and n >= self.settings.max_frames:
                break
            frame = self.provider.next()
            if frame is None:
                self.base.detail = "end of input"
                break
            if frame.media_time_s is not None:
                if not self.settings.recording.realtime:
                    due = time.monotonic()
                else:
                    media_start = frame.media_time_s if media_start is None else media_start
                    due = start + (frame.media_time_s - media_start)
            else:
                due = start + n * period
            wait = due - time.monotonic()
            if wait > 0:
                if stop.wait(wait):  # pacing; wakes at once on stop
                    break
            elif wait < -period:
                self.base.count("late_frames")
                start += -wait - period  # do not burst to catch up: stay on a fresh schedule
            self.publish(frame)
            n += 1
            self.base.heartbeat()
        self.base.stopping()
        return n
