"""The Zenoh implementation of the transport.

Transport rules (docs/design.md section 5): Zenoh's default congestion control DROP loses
back-to-back large puts, so publishers use BLOCK; subscribers hand samples to a newest-wins
``RingBuffer`` so a slow consumer bounds the stall instead of queueing stale frames. Zenoh's Python
callbacks run on non-daemon threads: everything here is closed by ``ZenohTransport.close()``.
"""

from __future__ import annotations

import contextlib
import json
import logging
import threading
from typing import Any, cast

import zenoh

from glareguard.bus.ring import RingBuffer, Sample
from glareguard.bus.settings import BusSettings
from glareguard.bus.transport import Closeable, Handle, QueryHandler, RingSubscription
from glareguard.errors import TransportError

log = logging.getLogger("glareguard.bus")


def build_config(settings: BusSettings) -> zenoh.Config:
    """A zenoh Config from the optional config file plus the explicit fields and overrides."""
    try:
        config = zenoh.Config.from_file(str(settings.config_file)) if settings.config_file else zenoh.Config()
        config.insert_json5("mode", json.dumps(settings.mode))
        config.insert_json5("scouting/multicast/enabled", json.dumps(settings.multicast_scouting))
        if settings.listen:
            config.insert_json5("listen/endpoints", json.dumps(settings.listen))
        if settings.connect:
            config.insert_json5("connect/endpoints", json.dumps(settings.connect))
        for key, value in settings.overrides.items():
            config.insert_json5(key, json.dumps(value))
    except (zenoh.ZError, ValueError, OSError) as exc:
        raise TransportError(f"invalid zenoh configuration: {exc}") from exc
    return config


def _quietly(obj: Any, method: str) -> None:
    """Call ``obj.<method>()``, ignoring the error zenoh raises when the session is already closed."""
    with contextlib.suppress(zenoh.ZError):
        getattr(obj, method)()


class _Wrapped(Handle):
    def __init__(self, inner: Any) -> None:
        self._inner = inner

    def _close(self) -> None:
        _quietly(self._inner, "undeclare")


class ShmPool:
    """The session's shared-memory pool, made on first use; ``buffer`` is None when it cannot help.

    A full pool (subscribers still hold its buffers) or a host without usable /dev/shm falls back to
    an ordinary put: shared memory saves copies, it never decides whether a sample is sent.
    """

    def __init__(self, size_bytes: int, min_bytes: int) -> None:
        self.size_bytes = size_bytes
        self.min_bytes = min_bytes
        self._provider: Any = None
        self._failed = size_bytes == 0
        self._lock = threading.Lock()
        self.shm_puts = 0  # large payloads sent from the pool ...
        self.plain_puts = 0  # ... and sent as they are (no pool, pool full, larger than the pool)

    def buffer(self, payload: bytes) -> Any:
        """A ZBytes in shared memory holding ``payload``, or None (send it as it is)."""
        if len(payload) < self.min_bytes:
            return None
        if self._failed or len(payload) > self.size_bytes:
            self.plain_puts += 1
            return None
        with self._lock:
            if self._provider is None:
                try:
                    self._provider = zenoh.shm.ShmProvider.default_backend(self.size_bytes)
                except Exception as exc:  # zenoh raises its own error types here, not only ZError
                    self._failed = True
                    self.plain_puts += 1
                    log.warning("no zenoh shared memory (%s): large payloads go over the network", exc)
                    return None
            try:
                buf = self._provider.alloc(len(payload), zenoh.shm.GarbageCollect(zenoh.shm.Defragment()))
            except Exception:
                self.plain_puts += 1
                return None  # pool full
        buf[:] = payload
        self.shm_puts += 1
        return zenoh.ZBytes(buf)


class ZenohPublisher(Handle):
    def __init__(self, session: zenoh.Session, key: str, pool: ShmPool | None = None) -> None:
        self.key = key
        self._pool = pool
        self._pub = session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)

    def put(self, payload: bytes) -> None:
        shm = self._pool.buffer(payload) if self._pool is not None else None
        try:
            self._pub.put(payload if shm is None else shm)
        except zenoh.ZError as exc:
            raise TransportError(f"publish on {self.key} failed: {exc}") from exc

    def _close(self) -> None:
        _quietly(self._pub, "undeclare")


class ZenohSubscription(RingSubscription):
    """A newest-only subscription (``capacity`` 1) keeps the received ``ZBytes`` and copies it out when
    it is read: a sample the next one overwrites is never copied (a monitor watching 30 frames/s of
    2 MB for one preview a second). Deeper rings copy on arrival, so they never hold many
    shared-memory buffers of their publishers' pools."""

    def __init__(self, session: zenoh.Session, key_expr: str, capacity: int) -> None:
        self.key_expr = key_expr
        self.ring = RingBuffer(capacity)
        ring = self.ring
        lazy = capacity == 1

        def on_sample(sample: zenoh.Sample) -> None:
            payload = sample.payload if lazy else sample.payload.to_bytes()
            ring.push(Sample(key=str(sample.key_expr), payload=cast(bytes, payload)))

        self._sub = session.declare_subscriber(key_expr, on_sample)

    @staticmethod
    def _copied(sample: Sample) -> Sample:
        if isinstance(sample.payload, bytes):
            return sample
        zb = cast(zenoh.ZBytes, sample.payload)
        return Sample(key=sample.key, payload=zb.to_bytes(), received_ns=sample.received_ns)

    def recv(self, timeout_s: float | None = None) -> Sample | None:
        sample = self.ring.recv(timeout_s)
        return None if sample is None else self._copied(sample)

    def try_recv(self) -> Sample | None:
        sample = self.ring.try_recv()
        return None if sample is None else self._copied(sample)

    def drain(self) -> list[Sample]:
        return [self._copied(s) for s in self.ring.drain()]

    def _close(self) -> None:
        self.ring.close()
        _quietly(self._sub, "undeclare")


class ZenohLiveliness(Handle):
    def __init__(self, session: zenoh.Session, key_expr: str) -> None:
        import threading

        self.key_expr = key_expr
        self._alive: set[str] = set()
        self._lock = threading.Lock()

        def on_change(sample: zenoh.Sample) -> None:
            key = str(sample.key_expr)
            with self._lock:
                if sample.kind == zenoh.SampleKind.PUT:
                    self._alive.add(key)
                else:
                    self._alive.discard(key)

        self._sub = session.liveliness().declare_subscriber(key_expr, on_change, history=True)

    def alive(self) -> set[str]:
        with self._lock:
            return set(self._alive)

    def _close(self) -> None:
        _quietly(self._sub, "undeclare")


class ZenohTransport(Handle):
    """A Zenoh session; ``with ZenohTransport(settings) as bus:`` opens it and closes everything after."""

    def __init__(self, settings: BusSettings | None = None) -> None:
        self.settings = settings or BusSettings()
        config = build_config(self.settings)
        try:
            self.session = zenoh.open(config)
        except zenoh.ZError as exc:
            raise TransportError(
                f"cannot open zenoh session (mode {self.settings.mode}, listen {self.settings.listen}, "
                f"connect {self.settings.connect}): {exc}"
            ) from exc
        self._handles: list[Handle] = []
        self.shm = ShmPool(self.settings.shm_pool_bytes, self.settings.shm_min_bytes)

    def _track(self, make: Any, what: str) -> Any:
        if self._closed:
            raise TransportError("transport is closed")
        try:
            handle = make()
        except zenoh.ZError as exc:
            raise TransportError(f"cannot declare {what}: {exc}") from exc
        # handles closed on their own (a monitor's preview subscriptions) are let go, not kept to the end
        self._handles = [h for h in self._handles if not h.closed]
        self._handles.append(handle)
        return handle

    def publisher(self, key: str) -> ZenohPublisher:
        return self._track(lambda: ZenohPublisher(self.session, key, self.shm), f"publisher {key}")  # type: ignore[no-any-return]

    def subscribe(self, key_expr: str, capacity: int = 1) -> ZenohSubscription:
        return self._track(  # type: ignore[no-any-return]
            lambda: ZenohSubscription(self.session, key_expr, capacity), f"subscriber {key_expr}"
        )

    def queryable(self, key_expr: str, handler: QueryHandler) -> Closeable:
        def on_query(query: zenoh.Query) -> None:
            try:
                for key, payload in handler(str(query.key_expr)):
                    query.reply(key, payload)
            except zenoh.ZError:
                pass  # the querier went away

        return self._track(  # type: ignore[no-any-return]
            lambda: _Wrapped(self.session.declare_queryable(key_expr, on_query, complete=False)),
            f"queryable {key_expr}",
        )

    def query(self, selector: str, timeout_s: float = 1.0) -> list[Sample]:
        try:
            replies = self.session.get(selector, timeout=timeout_s)
            out = []
            for reply in replies:
                sample = reply.ok
                if sample is not None:
                    out.append(Sample(key=str(sample.key_expr), payload=sample.payload.to_bytes()))
            return out
        except zenoh.ZError as exc:
            raise TransportError(f"query {selector} failed: {exc}") from exc

    def liveliness_token(self, key: str) -> Closeable:
        return self._track(  # type: ignore[no-any-return]
            lambda: _Wrapped(self.session.liveliness().declare_token(key)), f"liveliness token {key}"
        )

    def liveliness(self, key_expr: str) -> ZenohLiveliness:
        return self._track(  # type: ignore[no-any-return]
            lambda: ZenohLiveliness(self.session, key_expr), f"liveliness watch {key_expr}"
        )

    def _close(self) -> None:
        for handle in reversed(self._handles):
            handle.close()
        self._handles.clear()
        _quietly(self.session, "close")
