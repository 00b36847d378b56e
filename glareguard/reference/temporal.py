"""Temporal-filter-only reference depth (the Table IV ablation): no poses, image-space statistics.

D*(u) is the median of the valid depths at pixel u over the frames of the buffer (the same window as
the multi-view reference), provided at least ``min_valid`` of them are valid; else 0. A glare artifact
that stays at the same image position for a majority of the window becomes the median, which is the
circular-supervision failure the multi-view reference avoids.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
from pydantic import BaseModel, ConfigDict, Field

from glareguard.errors import InputError
from glareguard.reference.targets import check_depth

F32 = npt.NDArray[np.float32]


class TemporalSettings(BaseModel):
    """Window of the temporal-filter reference."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    past_frames: int = Field(default=4, ge=0)
    future_frames: int = Field(default=0, ge=0)
    min_valid: int = Field(default=3, ge=1)


def temporal_reference(depths_m: Sequence[F32], index: int, settings: TemporalSettings | None = None) -> F32:
    """Per-pixel median of valid depths over the window around ``index`` (0 where too few are valid)."""
    s = settings or TemporalSettings()
    if not 0 <= index < len(depths_m):
        raise InputError(f"frame index {index} outside 0..{len(depths_m) - 1}")
    lo, hi = max(0, index - s.past_frames), min(len(depths_m), index + s.future_frames + 1)
    window = []
    for j in range(lo, hi):
        check_depth(depths_m[j], f"depth[{j}]")
        window.append(depths_m[j])
    stack = np.stack(window).astype(np.float32)
    masked = np.where(stack > 0, stack, np.nan)
    count = np.sum(stack > 0, axis=0)
    with np.errstate(all="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            med = np.nanmedian(masked, axis=0)
    return np.where(count >= s.min_valid, med, 0.0).astype(np.float32)
