"""Sliding-window latency percentiles per stage."""

from __future__ import annotations

import threading
import time
from collections import deque

import numpy as np

QUANTILES = (50, 95, 99)


class LatencyWindow:
    """Keeps ``(time, ms)`` per stage for the last ``window_s`` seconds (at most ``max_samples``)."""

    def __init__(self, window_s: float = 10.0, max_samples: int = 2000) -> None:
        self.window_s = window_s
        self.max_samples = max_samples
        self._stages: dict[str, deque[tuple[float, float]]] = {}
        self._lock = threading.Lock()

    def add(self, stage: str, ms: float, now: float | None = None) -> None:
        t = time.monotonic() if now is None else now
        with self._lock:
            window = self._stages.setdefault(stage, deque(maxlen=self.max_samples))
            window.append((t, float(ms)))

    def summary(self, now: float | None = None) -> dict[str, dict[str, float]]:
        """Per stage: count, mean, p50, p95, p99, max (ms) over the window; empty stages are left out."""
        t = time.monotonic() if now is None else now
        out: dict[str, dict[str, float]] = {}
        with self._lock:
            for stage, window in self._stages.items():
                while window and window[0][0] < t - self.window_s:
                    window.popleft()
                if not window:
                    continue
                values = np.fromiter((v for _, v in window), dtype=np.float64, count=len(window))
                p = np.percentile(values, QUANTILES)
                out[stage] = {
                    "count": float(values.size),
                    "mean": float(values.mean()),
                    **{f"p{q}": float(x) for q, x in zip(QUANTILES, p, strict=True)},
                    "max": float(values.max()),
                }
        return out
