"""A bounded newest-wins buffer: what every subscriber hands its samples to.

A slow consumer never builds a queue of stale messages: when the buffer is full the oldest entry is
overwritten and counted, so a node can report how much it skipped.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Sample:
    """One received message: its key, payload and arrival time (``time.time_ns()``)."""

    key: str
    payload: bytes
    received_ns: int = field(default_factory=time.time_ns)


class RingBuffer:
    """Thread-safe ring of at most ``capacity`` samples; ``push`` overwrites the oldest when full."""

    def __init__(self, capacity: int = 1) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self._items: deque[Sample] = deque(maxlen=capacity)
        self._cond = threading.Condition()
        self._closed = False
        self.received = 0
        self.overwritten = 0

    def push(self, sample: Sample) -> None:
        with self._cond:
            if self._closed:
                return
            if len(self._items) == self._items.maxlen:
                self.overwritten += 1
            self._items.append(sample)
            self.received += 1
            self._cond.notify_all()

    def try_recv(self) -> Sample | None:
        with self._cond:
            return self._items.popleft() if self._items else None

    def recv(self, timeout_s: float | None = None) -> Sample | None:
        """The oldest buffered sample, waiting up to ``timeout_s`` (None: forever); None on timeout/close."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        with self._cond:
            while not self._items:
                if self._closed:
                    return None
                remaining = None if deadline is None else deadline - time.monotonic()
                if remaining is not None and remaining <= 0:
                    return None
                self._cond.wait(remaining)
            return self._items.popleft()

    def drain(self) -> list[Sample]:
        with self._cond:
            items = list(self._items)
            self._items.clear()
            return items

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()
