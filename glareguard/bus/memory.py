"""In-memory transport for unit tests of node logic: same semantics as Zenoh (newest-wins buffers,
wildcard key expressions, queryables, liveliness), delivered synchronously inside ``put``.

Several ``MemoryTransport`` objects on one ``MemoryHub`` behave like sessions on one network;
closing a transport drops its liveliness tokens, as a killed process's would.
"""

from __future__ import annotations

import threading
import time

from glareguard.bus.keyexpr import intersects
from glareguard.bus.ring import RingBuffer, Sample
from glareguard.bus.transport import Closeable, Handle, QueryHandler, RingSubscription
from glareguard.errors import TransportError


class MemoryHub:
    """The shared 'network' of in-memory transports."""

    def __init__(self) -> None:
        self.lock = threading.RLock()
        self.subscriptions: list[MemorySubscription] = []
        self.queryables: list[tuple[str, QueryHandler]] = []
        self.tokens: dict[str, int] = {}
        self.published: dict[str, int] = {}

    def deliver(self, key: str, payload: bytes) -> None:
        with self.lock:
            self.published[key] = self.published.get(key, 0) + 1
            targets = [s for s in self.subscriptions if intersects(s.key_expr, key)]
        sample = Sample(key=key, payload=payload, received_ns=time.time_ns())
        for sub in targets:
            sub.ring.push(sample)


class MemoryPublisher(Handle):
    def __init__(self, owner: MemoryTransport, key: str) -> None:
        self._owner = owner
        self.key = key

    def put(self, payload: bytes) -> None:
        if self._closed:
            raise TransportError(f"publisher on {self.key} is closed")
        self._owner.hub.deliver(self.key, bytes(payload))


class MemorySubscription(RingSubscription):
    def __init__(self, hub: MemoryHub, key_expr: str, capacity: int) -> None:
        self._hub = hub
        self.key_expr = key_expr
        self.ring = RingBuffer(capacity)

    def _close(self) -> None:
        self.ring.close()
        with self._hub.lock:
            if self in self._hub.subscriptions:
                self._hub.subscriptions.remove(self)


class _Callback(Handle):
    def __init__(self, on_close: list[object], action: object) -> None:
        self._action = action
        self._on_close = on_close

    def _close(self) -> None:
        self._action()  # type: ignore[operator]


class MemoryLiveliness(Handle):
    def __init__(self, hub: MemoryHub, key_expr: str) -> None:
        self._hub = hub
        self.key_expr = key_expr

    def alive(self) -> set[str]:
        with self._hub.lock:
            return {k for k, n in self._hub.tokens.items() if n > 0 and intersects(self.key_expr, k)}


class MemoryTransport(Handle):
    """A 'session' on ``hub`` (a private hub when none is given)."""

    def __init__(self, hub: MemoryHub | None = None) -> None:
        self.hub = hub or MemoryHub()
        self._handles: list[Handle] = []

    def _track(self, handle: Handle) -> Handle:
        if self._closed:
            raise TransportError("transport is closed")
        self._handles = [h for h in self._handles if not h.closed]  # as ZenohTransport._track
        self._handles.append(handle)
        return handle

    def publisher(self, key: str) -> MemoryPublisher:
        pub = MemoryPublisher(self, key)
        self._track(pub)
        return pub

    def subscribe(self, key_expr: str, capacity: int = 1) -> MemorySubscription:
        sub = MemorySubscription(self.hub, key_expr, capacity)
        self._track(sub)
        with self.hub.lock:
            self.hub.subscriptions.append(sub)
        return sub

    def queryable(self, key_expr: str, handler: QueryHandler) -> Closeable:
        entry = (key_expr, handler)
        with self.hub.lock:
            self.hub.queryables.append(entry)

        def remove() -> None:
            with self.hub.lock:
                if entry in self.hub.queryables:
                    self.hub.queryables.remove(entry)

        handle = _Callback([], remove)
        self._track(handle)
        return handle

    def query(self, selector: str, timeout_s: float = 1.0) -> list[Sample]:
        with self.hub.lock:
            handlers = [
                h for expr, h in self.hub.queryables if intersects(expr, selector) or expr == selector
            ]
        out: list[Sample] = []
        for handler in handlers:
            out.extend(Sample(key=k, payload=p) for k, p in handler(selector))
        return out

    def liveliness_token(self, key: str) -> Closeable:
        with self.hub.lock:
            self.hub.tokens[key] = self.hub.tokens.get(key, 0) + 1

        def drop() -> None:
            with self.hub.lock:
                self.hub.tokens[key] -= 1

        handle = _Callback([], drop)
        self._track(handle)
        return handle

    def liveliness(self, key_expr: str) -> MemoryLiveliness:
        watch = MemoryLiveliness(self.hub, key_expr)
        self._track(watch)
        return watch

    def _close(self) -> None:
        for handle in reversed(self._handles):
            handle.close()
        self._handles.clear()
