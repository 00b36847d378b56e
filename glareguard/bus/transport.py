"""The one small transport interface the nodes are written against (httpx-style: one Protocol, a real
Zenoh implementation and an in-memory one for unit tests of node logic).

Every handle is a context manager; closing the transport closes every handle it made, so a process
that exits its ``with`` block never hangs on a leftover subscriber thread.
"""

from __future__ import annotations

from collections.abc import Callable
from types import TracebackType
from typing import Protocol, Self

from glareguard.bus.ring import RingBuffer, Sample

# A queryable handler gets the queried key expression and returns (key, payload) replies.
QueryHandler = Callable[[str], list[tuple[str, bytes]]]


class Closeable(Protocol):
    def close(self) -> None: ...
    def __enter__(self) -> Self: ...
    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None: ...


class Publisher(Closeable, Protocol):
    key: str

    def put(self, payload: bytes) -> None:
        """Send ``payload``; blocks rather than drops when the link is congested."""


class Subscription(Closeable, Protocol):
    key_expr: str

    @property
    def received(self) -> int:
        """Samples that arrived so far."""

    @property
    def overwritten(self) -> int:
        """Samples overwritten unread because the consumer was behind (newest wins)."""

    def recv(self, timeout_s: float | None = None) -> Sample | None:
        """The next sample, waiting up to ``timeout_s``; None on timeout."""

    def try_recv(self) -> Sample | None: ...

    def drain(self) -> list[Sample]:
        """Every buffered sample, oldest first."""


class LivelinessWatch(Closeable, Protocol):
    key_expr: str

    def alive(self) -> set[str]:
        """Keys of the liveliness tokens currently alive under ``key_expr``."""


class Transport(Closeable, Protocol):
    def publisher(self, key: str) -> Publisher: ...

    def subscribe(self, key_expr: str, capacity: int = 1) -> Subscription:
        """Subscribe with a newest-wins buffer of ``capacity`` samples."""

    def queryable(self, key_expr: str, handler: QueryHandler) -> Closeable: ...

    def query(self, selector: str, timeout_s: float = 1.0) -> list[Sample]:
        """Ask the queryables matching ``selector``; their replies, waiting at most ``timeout_s``."""

    def liveliness_token(self, key: str) -> Closeable: ...

    def liveliness(self, key_expr: str) -> LivelinessWatch: ...


class Handle:
    """Base for handles: context manager calling ``close`` once."""

    _closed = False

    @property
    def closed(self) -> bool:
        return self._closed

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._close()

    def _close(self) -> None:
        pass

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


class RingSubscription(Handle):
    """A subscription whose samples land in ``self.ring``: the reading half every transport shares."""

    ring: RingBuffer

    @property
    def received(self) -> int:
        return self.ring.received

    @property
    def overwritten(self) -> int:
        return self.ring.overwritten

    def recv(self, timeout_s: float | None = None) -> Sample | None:
        return self.ring.recv(timeout_s)

    def try_recv(self) -> Sample | None:
        return self.ring.try_recv()

    def drain(self) -> list[Sample]:
        return self.ring.drain()
