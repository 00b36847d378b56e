"""The monitor node: subscribes to costmaps, reliability maps, heartbeats, slow-down triggers and the
services' liveliness tokens, feeds a ``MonitorState`` and serves the HTTP API with uvicorn."""

from __future__ import annotations

import threading
import time

from glareguard.bus.service import ServiceBase
from glareguard.bus.transport import Transport
from schemas import keys
from schemas.messages import Costmap, Heartbeat, ReliabilityMap, RgbdFrame, SlowdownTrigger
from services.monitor.settings import MonitorSettings
from services.monitor.state import MonitorState


class MonitorNode:
    def __init__(self, settings: MonitorSettings, transport: Transport) -> None:
        self.settings = settings
        rid = settings.robot_id
        self.base = ServiceBase(transport, rid, "monitor", settings.heartbeat_period_s)
        self.state = MonitorState(settings)
        # Costmaps are small and each one carries a latency sample: keep enough to never skip one.
        self._costmaps = transport.subscribe(keys.costmap(rid), capacity=256)
        self._reliability = transport.subscribe(keys.reliability(rid), capacity=1)
        self._frames = transport.subscribe(keys.rgbd(rid), capacity=1)  # for the overlay, newest only
        self._status = transport.subscribe(keys.status(rid), capacity=64)
        self._slowdown = transport.subscribe(keys.slowdown(rid), capacity=64)
        self._alive = transport.liveliness(keys.alive(rid))
        self._next_preview = 0.0
        self.base.state = "ok"

    def pump(self, timeout_s: float = 0.05) -> int:
        """Handle every buffered message, waiting up to ``timeout_s`` for a costmap; the count handled."""
        handled = 0
        first = self._costmaps.recv(timeout_s)
        for sample in ([first] if first else []) + self._costmaps.drain():
            cm = self.base.decode(sample, Costmap)
            if cm is not None:
                self.state.on_costmap(cm, sample.received_ns)
                handled += 1
        for sample in self._status.drain():
            hb = self.base.decode(sample, Heartbeat)
            if hb is not None:
                self.state.on_heartbeat(hb)
                handled += 1
        for sample in self._slowdown.drain():
            trig = self.base.decode(sample, SlowdownTrigger)
            if trig is not None:
                self.state.on_slowdown(trig)
                handled += 1
        now = time.monotonic()
        rel = self._reliability.try_recv()
        if rel is not None:
            self.state.count("reliability_received")
            if now >= self._next_preview:  # decoding a full map per frame would waste a core
                self._next_preview = now + self.settings.preview_interval_s
                rm = self.base.decode(rel, ReliabilityMap)
                if rm is not None:
                    self.state.on_reliability(rm)
                frame_sample = self._frames.try_recv()
                frame = self.base.decode(frame_sample, RgbdFrame) if frame_sample is not None else None
                if frame is not None and frame.rgb is not None:
                    self.state.on_rgb(frame.rgb)
            handled += 1
        self.state.set_alive({keys.service_of(k) for k in self._alive.alive()})
        self.state.counters["bad_messages"] = self.base.counters["bad_messages"]
        self.base.heartbeat()
        return handled

    def pump_until(self, stop: threading.Event) -> None:
        while not stop.is_set():
            self.pump(0.05)
        self.base.stopping()

    def serve(self, stop: threading.Event) -> None:
        """Serve HTTP until ``stop`` is set (or uvicorn gets SIGINT/SIGTERM), pumping the bus meanwhile."""
        import uvicorn

        from services.monitor.app import create_app

        server: uvicorn.Server | None = None

        def stopping() -> bool:  # set by us (stop) or by uvicorn's own SIGINT/SIGTERM handler
            return stop.is_set() or (server is not None and server.should_exit)

        server = uvicorn.Server(
            uvicorn.Config(
                create_app(self.state, stopping),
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
            server.run()
        finally:
            stop.set()
            pump.join(timeout=5.0)
