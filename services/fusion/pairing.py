"""Pairing source frames with reliability maps by sequence number: every frame is released exactly once,
in sequence order, with its map or without one. Pure: no bus, no codec, no clock of its own.

The reliability service serves the newest frame it has (it skips frames when it falls behind), so a
frame may never get a map. A frame at the head of the queue (the oldest one not yet released) is
released

- ``joined``: with its map, as soon as both are here;
- ``skipped``: without a map, as soon as a map for a *later* frame has arrived (the service serves in
  sequence order, so it moved past this frame);
- ``covered``: without a map, at once, when a map of an earlier frame says it covers this one too
  (``covers``: the reliability service computes one map per ``frame_stride`` frames and none for the
  frames in between, so waiting for theirs would only add latency; the caller reuses the covering map);
- ``late``: without a map, once it has waited ``deadline``: ``wait_periods`` x the source's frame
  period (the median interval of recent capture stamps) or, when ``latency_factor`` > 0, that factor x
  the longest of the recent joins' waits (the reliability stage's own latency: under CPU load it
  grows, and a deadline shorter than it would let no map join), whichever is longer; at least
  ``min_wait_s`` (bunched stamps, e.g. a recording replayed as fast as possible, must not starve
  it) and at most ``max_wait_s`` (also the deadline until there is an estimate);
- ``fallback``: without a map, at once, while the caller says not to wait (reliability maps stale);
- ``overflow``: without a map, when more than ``max_pending`` frames wait (the consumer stalled);
- ``reset``: at once, when the stream starts again at a lower sequence number (a restarted source)
  and this frame belongs to the old stream (with its map if that is here, else without).

Frames behind the head wait for it (the costmap is built in sequence order), each with its own
deadline. A map that arrives after its frame was released is counted (``maps_late``) and dropped; a
second map for a seq, or a second frame with the seq of a waiting or the last released frame, is counted
as a duplicate and dropped. A frame with a lower seq than one already here means the stream started
again (the same rule as ``glareguard.deploy.seqgaps``).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from statistics import median
from typing import Generic, Literal, TypeVar

F = TypeVar("F")
M = TypeVar("M")

Reason = Literal["joined", "covered", "skipped", "late", "fallback", "overflow", "reset"]
REASONS: tuple[Reason, ...] = ("joined", "covered", "skipped", "late", "fallback", "overflow", "reset")
COUNTERS = (
    "frames_duplicate",
    "maps_duplicate",
    "maps_late",
    "maps_unjoined",
    "stream_resets",
)


@dataclass(frozen=True)
class Released(Generic[F, M]):
    """One frame leaving the pairing: its map (None: fuse without reliability) and why."""

    seq: int
    frame: F
    map: M | None
    reason: Reason
    arrived: float  # the caller's clock (seconds) when the frame arrived


@dataclass(frozen=True)
class _Pending(Generic[F]):
    frame: F
    arrived: float


class FramePairing(Generic[F, M]):
    """Frames and maps in, released frames out (see the module docstring for the rules)."""

    def __init__(
        self,
        max_wait_s: float = 0.15,
        wait_periods: float = 2.0,
        max_pending: int = 16,
        min_wait_s: float = 0.05,
        period_window: int = 15,
        latency_factor: float = 0.0,
    ) -> None:
        if min(max_wait_s, wait_periods, min_wait_s) <= 0 or max_pending < 1 or period_window < 1:
            raise ValueError("the waits, max_pending and period_window must be positive")
        if latency_factor < 0:
            raise ValueError("latency_factor must not be negative")
        self.latency_factor = latency_factor
        self._join_waits: deque[float] = deque(maxlen=period_window)
        self.max_wait_s = max_wait_s
        self.min_wait_s = min(min_wait_s, max_wait_s)
        self.wait_periods = wait_periods
        self.max_pending = max_pending
        self._frames: dict[int, _Pending[F]] = {}
        self._old: list[tuple[int, _Pending[F], M | None]] = []  # of a stream that started again
        self._maps: dict[int, M] = {}
        self._released: int | None = None  # seq of the newest released frame of this stream
        self._newest_map: int | None = None  # newest map seq seen in this stream
        self._covered_until: int | None = None  # newest seq that a map said it covers
        self._joined: deque[int] = deque(maxlen=4 * max_pending)  # recently joined seqs
        self._last_stamp_ns: int | None = None
        self._periods: deque[float] = deque(maxlen=period_window)
        self.counters: dict[str, int] = {name: 0 for name in COUNTERS}
        self.released: dict[Reason, int] = {r: 0 for r in REASONS}

    # ---- inputs ------------------------------------------------------------------------------------
    def add_frame(self, seq: int, frame: F, arrived: float, stamp_ns: int | None = None) -> None:
        """A frame arrived at ``arrived`` (the caller's clock, seconds); ``stamp_ns`` its capture time."""
        if seq in self._frames or seq == self._released:
            self.counters["frames_duplicate"] += 1
            return
        newest = max(self._frames, default=self._released)
        if newest is not None and seq < newest:
            self._reset()
        if stamp_ns is not None:
            if self._last_stamp_ns is not None and stamp_ns > self._last_stamp_ns:
                self._periods.append((stamp_ns - self._last_stamp_ns) / 1e9)
            self._last_stamp_ns = stamp_ns
        self._frames[seq] = _Pending(frame, arrived)

    def add_map(self, seq: int, rmap: M, covers: int = 1) -> None:
        """A map for frame ``seq`` that also covers the ``covers - 1`` frames after it (no maps of theirs)."""
        if covers < 1:
            raise ValueError("covers must be at least 1")
        if covers > 1:
            # even a late map tells which frames not to wait for
            last = seq + covers - 1
            self._covered_until = last if self._covered_until is None else max(self._covered_until, last)
        if seq in self._maps or seq in self._joined:
            self.counters["maps_duplicate"] += 1
            return
        if self._released is not None and seq <= self._released:
            self.counters["maps_late"] += 1  # its frame was already released (or never came)
            return
        self._maps[seq] = rmap
        self._newest_map = seq if self._newest_map is None else max(self._newest_map, seq)
        while len(self._maps) > self.max_pending:
            del self._maps[min(self._maps)]
            self.counters["maps_unjoined"] += 1

    def _reset(self) -> None:
        """The stream went back (a restarted source): release what is left of the old one at once."""
        self.counters["stream_resets"] += 1
        for seq in sorted(self._frames):
            self._old.append((seq, self._frames[seq], self._maps.pop(seq, None)))
        self._frames.clear()
        self.counters["maps_unjoined"] += len(self._maps)
        self._maps.clear()
        self._released = None
        self._newest_map = None
        self._covered_until = None
        self._joined.clear()
        self._last_stamp_ns = None
        self._periods.clear()

    # ---- outputs -----------------------------------------------------------------------------------
    @property
    def period_s(self) -> float | None:
        """The source's frame period (median of recent capture-stamp intervals), None before two frames."""
        return median(self._periods) if self._periods else None

    @property
    def deadline_s(self) -> float:
        """How long a frame waits for its map."""
        period = self.period_s
        if period is None:
            return self.max_wait_s
        wait = self.wait_periods * period
        if self.latency_factor > 0 and self._join_waits:
            wait = max(wait, self.latency_factor * max(self._join_waits))
        return min(self.max_wait_s, max(self.min_wait_s, wait))

    @property
    def pending(self) -> int:
        return len(self._frames) + len(self._old)

    def next_deadline(self, now: float) -> float | None:
        """Seconds until the oldest waiting frame's deadline (0 when it has passed); None with no frame."""
        if self._old:
            return 0.0
        if not self._frames:
            return None
        head = self._frames[min(self._frames)]
        return max(0.0, head.arrived + self.deadline_s - now)

    def release(self, now: float, wait_for_maps: bool = True) -> list[Released[F, M]]:
        """Frames that can go now, oldest first. ``wait_for_maps=False``: do not wait (fallback)."""
        out: list[Released[F, M]] = []
        for seq, old, old_map in self._old:
            why: Reason = "reset" if old_map is None else "joined"
            self.released[why] += 1
            out.append(Released(seq, old.frame, old_map, why, old.arrived))
        self._old.clear()
        deadline = self.deadline_s
        while self._frames:
            seq = min(self._frames)
            p = self._frames[seq]
            rmap = self._maps.get(seq)
            reason: Reason
            if rmap is not None:
                reason = "joined"
            elif not wait_for_maps:
                reason = "fallback"
            elif self._covered_until is not None and seq <= self._covered_until:
                reason = "covered"
            elif self._newest_map is not None and self._newest_map > seq:
                reason = "skipped"
            elif now - p.arrived >= deadline:
                reason = "late"
            elif len(self._frames) > self.max_pending:
                reason = "overflow"
            else:
                break
            del self._frames[seq]
            self._maps.pop(seq, None)
            self._released = seq
            if rmap is not None:
                self._joined.append(seq)
                self._join_waits.append(max(0.0, now - p.arrived))
            # maps older than the released frame can never join: their frames never came
            for stale in [s for s in self._maps if s < seq]:
                del self._maps[stale]
                self.counters["maps_unjoined"] += 1
            self.released[reason] += 1
            out.append(Released(seq, p.frame, rmap, reason, p.arrived))
        return out
