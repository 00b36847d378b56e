"""The monitor node: for every watched robot, subscribes to costmaps, reliability maps, heartbeats,
slow-down triggers and the services' liveliness tokens, feeds that robot's ``MonitorState`` (in one
``FleetState``) and serves the HTTP API with uvicorn."""

from __future__ import annotations

import socket
import threading
import time

from glareguard.bus.ring import Sample
from glareguard.bus.service import M, ServiceBase
from glareguard.bus.transport import Subscription, Transport
from glareguard.schemas import keys
from glareguard.schemas.messages import Costmap, Heartbeat, ReliabilityMap, RgbdFrame, SlowdownTrigger
from glareguard.services.monitor.settings import MonitorSettings
from glareguard.services.monitor.state import FleetState, MonitorState


class _RobotFeed:
    """The subscriptions of one watched robot, feeding its ``MonitorState``.

    Costmaps, heartbeats and slow-down triggers are subscribed for good. Reliability maps and, for the
    overlay, frames are the wire's largest messages and only feed a preview: each is subscribed while a
    preview is due and dropped once it delivered one, so the robot's maps and frames stream to this
    process about once per ``preview_interval_s`` instead of at the camera rate."""

    def __init__(
        self, transport: Transport, rid: str, state: MonitorState, rgb_overlay: bool = False
    ) -> None:
        self.rid = rid
        self.state = state
        self._transport = transport
        self._rgb_overlay = rgb_overlay
        # Costmaps are small and each one carries a latency sample: keep enough to never skip one.
        self.costmaps = transport.subscribe(keys.costmap(rid), capacity=256)
        self.reliability: Subscription | None = None
        self.frames: Subscription | None = None
        self.status = transport.subscribe(keys.status(rid), capacity=64)
        self.slowdown = transport.subscribe(keys.slowdown(rid), capacity=64)
        self.alive = transport.liveliness(keys.alive(rid))
        self.next_preview = 0.0

    def open_previews(self) -> None:
        if self.reliability is None:
            self.reliability = self._transport.subscribe(keys.reliability(self.rid), capacity=1)
        if self._rgb_overlay and self.frames is None:
            self.frames = self._transport.subscribe(keys.rgbd(self.rid), capacity=1)

    def take_map(self) -> Sample | None:
        """The newest reliability map if one came; the subscription ends with it."""
        sample, self.reliability = _take_one(self.reliability)
        return sample

    def take_frame(self) -> Sample | None:
        """The newest frame if one came; the subscription ends with it."""
        sample, self.frames = _take_one(self.frames)
        return sample


def _take_one(sub: Subscription | None) -> tuple[Sample | None, Subscription | None]:
    """A preview subscription's newest sample, if one came, and the subscription (None once closed)."""
    if sub is None:
        return None, None
    sample = sub.try_recv()
    if sample is None:
        return None, sub
    sub.close()
    return sample, None


class MonitorNode:
    """Watches every robot of ``settings.robot_ids`` (one subscription set each) and announces itself
    (liveliness token + heartbeat ``monitor``) under each of them."""

    def __init__(self, settings: MonitorSettings, transport: Transport) -> None:
        self.settings = settings
        self.fleet = FleetState(settings)
        self.bases = {
            rid: ServiceBase(transport, rid, "monitor", settings.heartbeat_period_s)
            for rid in settings.robot_ids
        }
        self.base = self.bases[settings.robot_id]
        self._feeds = [
            _RobotFeed(transport, rid, self.fleet.robots[rid], settings.rgb_overlay)
            for rid in settings.robot_ids
        ]
        for base in self.bases.values():
            base.state = "ok"

    @property
    def state(self) -> MonitorState:
        """The default (first) robot's state."""
        return self.fleet.default

    def _decode(self, feed: _RobotFeed, sample: Sample, model: type[M]) -> M | None:
        """Decode with that robot's base: a message whose header names another robot is bad."""
        base = self.bases[feed.rid]
        msg = base.decode(sample, model)
        feed.state.counters["bad_messages"] = base.counters["bad_messages"]
        return msg

    def pump(self, timeout_s: float = 0.05) -> int:
        """Handle every buffered message of every robot, waiting up to ``timeout_s`` for a costmap of
        the default robot (costmaps are stamped on arrival, so waiting delays no latency sample);
        the count handled."""
        handled = 0
        for k, feed in enumerate(self._feeds):
            first = feed.costmaps.recv(timeout_s) if k == 0 else None
            handled += self._pump_feed(feed, first)
        for base in self.bases.values():
            base.heartbeat()
        return handled

    def _pump_feed(self, feed: _RobotFeed, first: Sample | None) -> int:
        handled = 0
        state = feed.state
        for sample in ([first] if first else []) + feed.costmaps.drain():
            cm = self._decode(feed, sample, Costmap)
            if cm is not None:
                state.on_costmap(cm, sample.received_ns)
                handled += 1
        for sample in feed.status.drain():
            hb = self._decode(feed, sample, Heartbeat)
            if hb is not None:
                state.on_heartbeat(hb)
                handled += 1
        for sample in feed.slowdown.drain():
            trig = self._decode(feed, sample, SlowdownTrigger)
            if trig is not None:
                state.on_slowdown(trig)
                handled += 1
        now = time.monotonic()
        if now >= feed.next_preview:  # receiving every map and frame would cost a camera's bandwidth
            feed.open_previews()
            rel = feed.take_map()
            if rel is not None:
                state.count("reliability_received")
                feed.next_preview = now + self.settings.preview_interval_s
                rm = self._decode(feed, rel, ReliabilityMap)
                if rm is not None:
                    state.on_reliability(rm)
                handled += 1
        frame_sample = feed.take_frame()
        if frame_sample is not None:
            frame = self._decode(feed, frame_sample, RgbdFrame)
            if frame is not None and frame.rgb is not None:
                state.on_rgb(frame.rgb)
            handled += 1
        state.set_alive({keys.service_of(k) for k in feed.alive.alive()})
        return handled

    def pump_until(self, stop: threading.Event) -> None:
        while not stop.is_set():
            self.pump(0.05)
        for base in self.bases.values():
            base.stopping()

    def serve(self, stop: threading.Event, sock: socket.socket | None = None) -> None:
        """Serve HTTP until ``stop`` is set (or uvicorn gets SIGINT/SIGTERM), pumping the bus meanwhile;
        on ``sock`` when given (already bound), else on the settings' host and port."""
        import uvicorn

        from glareguard.services.monitor.app import create_app

        server: uvicorn.Server | None = None

        def stopping() -> bool:  # set by us (stop) or by uvicorn's own SIGINT/SIGTERM handler
            return stop.is_set() or (server is not None and server.should_exit)

        server = uvicorn.Server(
            uvicorn.Config(
                create_app(self.fleet, stopping),
                host=self.settings.host,
                port=self.settings.port,
                log_level="warning",
                access_log=False,
                lifespan="off",
                timeout_graceful_shutdown=1,  # an open /events stream must not hold the exit
            )
        )
        pump = threading.Thread(target=self.pump_until, args=(stop,), name="monitor-pump", daemon=True)

        def stop_server() -> None:
            stop.wait()
            server.should_exit = True

        watcher = threading.Thread(target=stop_server, name="monitor-stop", daemon=True)
        pump.start()
        watcher.start()
        try:
            server.run(sockets=None if sock is None else [sock])
        finally:
            stop.set()
            pump.join(timeout=5.0)
