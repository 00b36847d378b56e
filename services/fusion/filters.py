"""Depth filters that run before an integrator: none (``PassThrough``), the spatial median and the
temporal rejection baselines. Each owns its per-pixel state and clears it in ``reset()``."""

from __future__ import annotations

from typing import Protocol

import numpy as np
import numpy.typing as npt

from glareguard.camera import Intrinsics
from glareguard.services.fusion.baselines.median import median_filter_depth
from glareguard.services.fusion.baselines.temporal import TemporalFilter
from glareguard.services.fusion.settings import FusionSettings

F32 = npt.NDArray[np.float32]


class DepthFilter(Protocol):
    def apply(self, depth_m: F32) -> F32:
        """Filtered float32 (H, W) metres (0 = no measurement) of a checked frame."""

    def reset(self) -> None: ...


def range_gated(depth_m: F32, settings: FusionSettings) -> F32:
    """``depth_m`` with measurements outside [range_min_m, range_max_m] set to 0 (compared in float64)."""
    s = settings.sensor
    d64 = depth_m.astype(np.float64)
    ok = (d64 >= s.range_min_m) & (d64 <= s.range_max_m)
    return np.where(ok, depth_m, np.float32(0.0)).astype(np.float32)


class PassThrough:
    """No filter: the integrator sees the measured depth."""

    def apply(self, depth_m: F32) -> F32:
        return depth_m

    def reset(self) -> None:
        pass


class SpatialMedian:
    """The spatial median baseline: a hole-aware k x k median of each frame (stateless)."""

    def __init__(self, settings: FusionSettings) -> None:
        self.kernel = settings.baselines.median_kernel
        self.min_valid_fraction = settings.baselines.median_min_valid_fraction

    def apply(self, depth_m: F32) -> F32:
        return median_filter_depth(depth_m, self.kernel, self.min_valid_fraction)

    def reset(self) -> None:
        pass


class TemporalRejection:
    """The temporal rejection baseline on range-gated depth (per-pixel EMA and persistence)."""

    def __init__(self, settings: FusionSettings, intrinsics: Intrinsics) -> None:
        b = settings.baselines
        self.settings = settings
        self.filter = TemporalFilter(
            intrinsics.shape,
            alpha=b.temporal_alpha,
            delta_m=b.temporal_delta / intrinsics.depth_scale,
            persistence_valid=b.temporal_persistence_valid,
            persistence_window=b.temporal_persistence_window,
        )

    def apply(self, depth_m: F32) -> F32:
        return self.filter.apply(range_gated(depth_m, self.settings))

    def reset(self) -> None:
        self.filter.reset()
