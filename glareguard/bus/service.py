"""What every service node shares: its liveliness token, periodic heartbeats, counters and the
handling of bad messages (counted, logged with their sequence number, dropped)."""

from __future__ import annotations

import logging
import os
import threading
import time
from typing import Protocol, TypeVar

from pydantic import BaseModel

from glareguard.bus.ring import Sample
from glareguard.bus.transport import Closeable, Publisher, Transport
from glareguard.errors import SchemaError
from glareguard.schemas import codec, keys
from glareguard.schemas.messages import Header, Heartbeat, ServiceState

M = TypeVar("M", bound=BaseModel)


class ServiceBase:
    """Liveliness token + heartbeat publisher + counters for service ``name`` of ``robot_id``."""

    def __init__(
        self,
        transport: Transport,
        robot_id: str,
        name: str,
        heartbeat_period_s: float = 0.5,
        max_bytes: int = codec.DEFAULT_MAX_BYTES,
    ) -> None:
        self.transport = transport
        self.robot_id = robot_id
        self.name = name
        self.heartbeat_period_s = heartbeat_period_s
        self.max_bytes = max_bytes
        self.log = logging.getLogger(f"glareguard.{name}")
        self.counters: dict[str, int] = {"bad_messages": 0}
        self.state: ServiceState = "starting"
        self.mode = ""
        self.detail = ""
        self._started = time.monotonic()
        self._hb_seq = 0
        self._next_hb = 0.0
        self._hb_pub: Publisher = transport.publisher(keys.status(robot_id, name))
        self._token: Closeable = transport.liveliness_token(keys.alive(robot_id, name))

    def count(self, name: str, n: int = 1) -> None:
        self.counters[name] = self.counters.get(name, 0) + n

    def header(self, seq: int, stamp_ns: int, timings_ms: dict[str, float] | None = None) -> Header:
        return Header(robot_id=self.robot_id, seq=seq, stamp_ns=stamp_ns, timings_ms=timings_ms or {})

    def decode(self, sample: Sample, model: type[M]) -> M | None:
        """Decode ``sample`` or count, log (with its seq when readable) and drop it."""
        try:
            msg = codec.decode(sample.payload, model, self.max_bytes)
        except SchemaError as exc:
            self.count("bad_messages")
            self.log.warning("dropped bad message on %s: %s", sample.key, exc)
            return None
        header = getattr(msg, "header", None)
        if header is not None and header.robot_id != self.robot_id:
            self.count("bad_messages")
            self.log.warning(
                "dropped message for robot %s on %s (seq %d)", header.robot_id, sample.key, header.seq
            )
            return None
        return msg

    def heartbeat(self, force: bool = False) -> bool:
        """Publish a heartbeat if one is due (or ``force``); True when one was sent."""
        now = time.monotonic()
        if not force and now < self._next_hb:
            return False
        self._next_hb = now + self.heartbeat_period_s
        hb = Heartbeat(
            header=self.header(self._hb_seq, time.time_ns()),
            service=self.name,
            state=self.state,
            mode=self.mode,
            detail=self.detail[:2000],
            pid=os.getpid(),
            uptime_s=now - self._started,
            period_s=self.heartbeat_period_s,
            counters=dict(self.counters),
        )
        self._hb_seq += 1
        self._hb_pub.put(codec.encode(hb))
        return True

    def stopping(self) -> None:
        """Announce a clean stop (the token goes when the transport closes)."""
        self.state = "stopping"
        self.heartbeat(force=True)


class StepNode(Protocol):
    """A node the runtime drives: ``step`` waits up to its timeout for input and handles it."""

    base: ServiceBase

    def step(self, timeout_s: float) -> object: ...


def run_steps(node: StepNode, stop: threading.Event, timeout_s: float = 0.05) -> None:
    """The loop the service runtime owns for step nodes: step, heartbeat, until ``stop``; then announce
    the stop."""
    while not stop.is_set():
        node.step(timeout_s)
        node.base.heartbeat()
    node.base.stopping()
