"""The slow-down policy of the fusion service: what the robot is told about the costmap it gets. Pure.

Causes, most severe first (the trigger names the first that holds):

1. ``reliability_stale``: fusion is in fallback (no reliability map for ``reliability_timeout_s``);
   every costmap is validity gating only.
2. ``ungated_frames``: more than ``max_ungated_share`` of the costmaps published in the last
   ``window_s`` were fused without the reliability gate. The map then is not what it claims, even if
   each such frame alone is "just one frame".
3. ``low_reliability``: the engine's degraded mode (smoothed low-reliability ratio with hysteresis,
   ``degraded.py``).

Otherwise ``clear``. The window is a sliding one over publish times, so the trigger clears by itself
``window_s`` after the last ungated costmap once the share falls back under the limit.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from glareguard.schemas.messages import SlowdownReason


@dataclass(frozen=True)
class SlowdownDecision:
    active: bool
    reason: SlowdownReason
    ungated_share: float


class SlowdownPolicy:
    """``record`` every published costmap, ``decide`` whenever the trigger is (re)published."""

    def __init__(self, window_s: float = 1.0, max_ungated_share: float = 0.02) -> None:
        if window_s <= 0 or not 0.0 <= max_ungated_share < 1.0:
            raise ValueError("window_s must be positive and max_ungated_share in [0, 1)")
        self.window_s = window_s
        self.max_ungated_share = max_ungated_share
        self._recent: deque[tuple[float, bool]] = deque()

    def record(self, now_s: float, gated: bool) -> None:
        """One costmap published at ``now_s`` (seconds, any monotonic clock)."""
        self._recent.append((now_s, gated))
        self._expire(now_s)

    def _expire(self, now_s: float) -> None:
        cutoff = now_s - self.window_s
        while self._recent and self._recent[0][0] < cutoff:
            self._recent.popleft()

    def ungated_share(self, now_s: float) -> float:
        """Share of the window's costmaps fused without the gate (0.0 with none in the window)."""
        self._expire(now_s)
        if not self._recent:
            return 0.0
        return sum(1 for _, gated in self._recent if not gated) / len(self._recent)

    def decide(self, now_s: float, fallback: bool, degraded: bool) -> SlowdownDecision:
        share = self.ungated_share(now_s)
        if fallback:
            return SlowdownDecision(True, "reliability_stale", share)
        if share > self.max_ungated_share:
            return SlowdownDecision(True, "ungated_frames", share)
        if degraded:
            return SlowdownDecision(True, "low_reliability", share)
        return SlowdownDecision(False, "clear", share)

    def reset(self) -> None:
        self._recent.clear()
