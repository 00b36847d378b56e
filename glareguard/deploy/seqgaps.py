"""Sequence-gap accounting at a subscriber: every missing sequence number is counted, never hidden.

A costmap carries the ``header.seq`` of the source frame it fused. Between two received maps with
seq ``a`` then ``b``:

- ``b == a + 1``: in order;
- ``b > a + 1``: a gap of ``b - a - 1`` numbers (lost on a link, or skipped upstream by a busy
  service: the subscriber cannot tell which, so the heartbeats' skip counters are reported beside it);
- ``b == a``: a duplicate;
- ``b < a``: the stream went back (a restarted source starts again at 0): a reset, not a gap.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field


@dataclass
class SeqTracker:
    """Counts received, gaps (missing numbers), gap events, duplicates and resets of one stream."""

    received: int = 0
    missing: int = 0
    gap_events: int = 0
    largest_gap: int = 0
    duplicates: int = 0
    resets: int = 0
    first_seq: int | None = None
    last_seq: int | None = None
    gaps: list[tuple[int, int]] = field(default_factory=list)  # (after seq, missing count), newest last
    keep_gaps: int = 100

    def push(self, seq: int) -> int:
        """Account for ``seq``; returns how many numbers were missing just before it."""
        if seq < 0:
            raise ValueError(f"sequence numbers are non-negative, got {seq}")
        self.received += 1
        last = self.last_seq
        self.last_seq = seq
        if last is None:
            self.first_seq = seq
            return 0
        if seq == last:
            self.duplicates += 1
            return 0
        if seq < last:
            self.resets += 1
            return 0
        missing = seq - last - 1
        if missing:
            self.missing += missing
            self.gap_events += 1
            self.largest_gap = max(self.largest_gap, missing)
            self.gaps.append((last, missing))
            del self.gaps[: -self.keep_gaps]
        return missing

    def as_dict(self) -> dict[str, object]:
        out = asdict(self)
        out.pop("keep_gaps")
        out["gaps"] = [list(g) for g in self.gaps]
        return out
