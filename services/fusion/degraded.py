"""Degraded sensing mode (paper Discussion C): smoothed low-reliability ratio with on/off hysteresis.

ratio = (pixels with R < tau_R) / denominator. With ``denominator = "valid"`` (default) that is the
share of *valid* pixels (depth in the sensor range) whose reliability is below tau_R; a frame with no
valid pixel at all counts as ratio 1.0 (nothing trustworthy was seen). With ``"all"`` the denominator
is every pixel and holes count as low reliability when the estimator gives them R < tau_R.
The ratio is EMA-smoothed (s <- alpha ratio + (1 - alpha) s, the first frame sets s = ratio); the mode
turns on when s >= on_ratio and off when s < off_ratio.
"""

from __future__ import annotations

from dataclasses import dataclass

from glareguard.services.fusion.settings import DegradedSettings


@dataclass(frozen=True)
class DegradedStatus:
    """This frame's raw ratio, the smoothed ratio and the mode."""

    ratio: float
    smoothed: float
    degraded: bool


class DegradedMonitor:
    """Stateful smoother of the low-reliability ratio; ``update`` once per frame."""

    def __init__(self, cfg: DegradedSettings) -> None:
        self.cfg = cfg
        self.smoothed: float | None = None
        self.degraded = False

    def ratio(self, n_low_valid: int, n_valid: int, n_low_all: int, n_pixels: int) -> float:
        """The frame's ratio for the configured denominator."""
        if self.cfg.denominator == "all":
            return n_low_all / n_pixels if n_pixels else 1.0
        return n_low_valid / n_valid if n_valid else 1.0

    def update(self, ratio: float) -> DegradedStatus:
        """Fold one frame's ratio in and return the new status."""
        a = self.cfg.alpha
        self.smoothed = ratio if self.smoothed is None else a * ratio + (1.0 - a) * self.smoothed
        if self.degraded:
            self.degraded = self.smoothed >= self.cfg.off_ratio
        else:
            self.degraded = self.smoothed >= self.cfg.on_ratio
        return DegradedStatus(ratio=ratio, smoothed=self.smoothed, degraded=self.degraded)

    def reset(self) -> None:
        """Forget the history."""
        self.smoothed = None
        self.degraded = False
