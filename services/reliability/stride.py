"""Choosing ``frame_stride`` from the CPU the service finds (``frame_stride: auto``). Pure: no clock of
its own, no bus.

The reliability service needs ``rate x t_map / stride`` of a core per camera, where ``t_map`` is the
wall time one map takes here (inference, pre- and post-processing) and ``rate`` the camera's frame
rate. On a busy host ``t_map`` grows (the process waits for a core), so the same rule that keeps a quiet
host at stride 1 moves a loaded one to 2 or 3 instead of letting it fall behind: a frame the service
falls behind on costs fusion a join wait and then maybe the frame, while a frame it announces as
covered is fused at once with the covering map (within fusion's reuse bounds).

Rule: the stride is the smallest s in 1..``max_stride`` whose load sum(rate_c) x t_map / s is at most
``budget_cores``. It goes up as soon as the load at the current stride exceeds the budget, and down only
when the load at the lower stride stays within ``margin`` x budget, so it does not flap at the edge.
``t_map`` is an exponential average of the measured map times; each camera's frame period is the median
of its recent capture-stamp intervals divided by the seq steps between them, so frames the service never
saw (overwritten while it was busy) still count toward the rate it must serve.
"""

from __future__ import annotations

import math
from collections import deque
from statistics import median


class StrideController:
    """``observe_frame`` for every frame, ``observe_map`` for every computed map; ``stride`` to use."""

    def __init__(
        self,
        max_stride: int,
        budget_cores: float,
        alpha: float = 0.1,
        margin: float = 0.8,
        window: int = 15,
    ) -> None:
        if max_stride < 1 or budget_cores <= 0 or not 0 < alpha <= 1 or not 0 < margin <= 1 or window < 2:
            raise ValueError(
                "need max_stride >= 1, budget_cores > 0, 0 < alpha <= 1, 0 < margin <= 1, window >= 2"
            )
        self.max_stride = max_stride
        self.budget_cores = budget_cores
        self.alpha = alpha
        self.margin = margin
        self._window = window
        self._t_map_s: float | None = None
        self._last: dict[str, tuple[int, int]] = {}  # camera -> (seq, stamp_ns) of its newest frame
        self._intervals: dict[str, deque[float]] = {}
        self.stride = 1

    def observe_frame(self, camera_id: str, seq: int, stamp_ns: int) -> None:
        """Frame ``seq`` of ``camera_id`` captured at ``stamp_ns`` (seq or stamp going back: a restart)."""
        last = self._last.get(camera_id)
        self._last[camera_id] = (seq, stamp_ns)
        if last is None or seq <= last[0] or stamp_ns <= last[1]:
            self._intervals.pop(camera_id, None)
            return
        period_s = (stamp_ns - last[1]) / 1e9 / (seq - last[0])
        self._intervals.setdefault(camera_id, deque(maxlen=self._window)).append(period_s)

    def rate_hz(self) -> float:
        """Frames per second over all cameras (0 before two frames of any camera)."""
        return sum(1.0 / median(iv) for iv in self._intervals.values() if iv)

    def load_cores(self, stride: int) -> float | None:
        """Cores that computing one map per ``stride`` frames would take (None before a map is timed)."""
        if self._t_map_s is None:
            return None
        return self.rate_hz() * self._t_map_s / stride

    def observe_map(self, seconds: float) -> int:
        """One map took ``seconds`` (wall time); returns the stride for the next frames."""
        if not math.isfinite(seconds) or seconds < 0:
            raise ValueError(f"map time must be a finite non-negative number, got {seconds}")
        t = self._t_map_s
        self._t_map_s = seconds if t is None else (1 - self.alpha) * t + self.alpha * seconds
        s = self.stride
        load = self.load_cores(s)
        assert load is not None
        while s < self.max_stride and load > self.budget_cores:
            s += 1
            load = self.load_cores(s) or 0.0
        while s > 1 and (self.load_cores(s - 1) or 0.0) <= self.margin * self.budget_cores:
            s -= 1
        self.stride = s
        return s
