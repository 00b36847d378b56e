"""The compactor service: republishes a robot's costmaps deflated on ``glareguard/<robot>/costmap/zlib``
(``schemas.encoding``), so a subscriber across a slow link can pick the smaller key."""

from __future__ import annotations

import threading
import time

from pydantic import BaseModel, ConfigDict, Field

from glareguard.bus.service import ServiceBase
from glareguard.bus.settings import BusSettings
from glareguard.bus.transport import Transport
from glareguard.schemas.encoding import compress, costmap_key
from glareguard.schemas.messages import ROBOT_ID_PATTERN


class CompactorSettings(BaseModel):
    model_config = ConfigDict(extra="forbid")

    robot_id: str = Field(default="robot", pattern=ROBOT_ID_PATTERN)
    bus: BusSettings = Field(default_factory=BusSettings)
    heartbeat_period_s: float = Field(default=0.5, gt=0)


class CompactRelay:
    """Republishes ``robot_id``'s full costmaps compressed; counts what it did and the byte ratio."""

    def __init__(self, transport: Transport, robot_id: str) -> None:
        self._sub = transport.subscribe(costmap_key(robot_id), capacity=64)
        self._pub = transport.publisher(costmap_key(robot_id, "zlib"))
        self.relayed = 0
        self.bytes_in = 0
        self.bytes_out = 0
        self.compress_s = 0.0

    @property
    def ratio(self) -> float | None:
        """Full bytes per compact byte so far (None before the first costmap)."""
        return self.bytes_in / self.bytes_out if self.bytes_out else None

    def pump(self, timeout_s: float = 0.1) -> int:
        first = self._sub.recv(timeout_s)
        samples = ([first] if first else []) + self._sub.drain()
        for sample in samples:
            t0 = time.perf_counter()
            out = compress(sample.payload)
            self.compress_s += time.perf_counter() - t0
            self._pub.put(out)
            self.relayed += 1
            self.bytes_in += len(sample.payload)
            self.bytes_out += len(out)
        return len(samples)

    def run(self, stop: threading.Event) -> None:
        while not stop.is_set():
            self.pump(0.1)


class CompactorNode:
    """``CompactRelay`` with the service's liveliness token, heartbeat and counters."""

    def __init__(self, settings: CompactorSettings, transport: Transport) -> None:
        self.base = ServiceBase(transport, settings.robot_id, "compactor", settings.heartbeat_period_s)
        self.relay = CompactRelay(transport, settings.robot_id)
        self.base.state = "ok"
        self.base.heartbeat(force=True)

    def step(self, timeout_s: float = 0.1) -> int:
        n = self.relay.pump(timeout_s)
        r = self.relay
        self.base.counters.update(relayed=r.relayed, bytes_in=r.bytes_in, bytes_out=r.bytes_out)
        return n


def build(settings: CompactorSettings, transport: Transport) -> CompactorNode:
    """The service runtime's entry (``glareguard.launch.registry``)."""
    return CompactorNode(settings, transport)
