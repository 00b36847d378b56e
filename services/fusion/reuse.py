"""Reusing the newest reliability map for a frame that has none of its own, within bounds. Pure.

A reliability map is anchored to the image it was computed from. For a frame close in time and pose
to that image the same pixels see nearly the same surfaces, so the map still says which measurements
to trust; further away it would gate the wrong pixels. A map is reused only while

- the frame's capture stamp is at most ``max_age_s`` from the map's frame, and
- the camera moved at most ``max_translation_m`` and turned at most ``max_rotation_deg`` between them.

Otherwise there is no map to reuse and the caller decides (drop the frame, or fuse it ungated).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np
import numpy.typing as npt

M = TypeVar("M")
F64 = npt.NDArray[np.float64]


def pose_change(a: F64, b: F64) -> tuple[float, float]:
    """Translation (m) and rotation angle (deg) between two rigid (4, 4) poses."""
    dt = float(np.linalg.norm(a[:3, 3] - b[:3, 3]))
    r = a[:3, :3].T @ b[:3, :3]
    cos = max(-1.0, min(1.0, (float(np.trace(r)) - 1.0) / 2.0))
    return dt, math.degrees(math.acos(cos))


@dataclass(frozen=True)
class _Kept(Generic[M]):
    rmap: M
    pose: F64
    stamp_ns: int


class MapReuse(Generic[M]):
    """Holds the newest map that joined its frame; ``find`` returns it for a nearby frame."""

    def __init__(self, max_age_s: float, max_translation_m: float, max_rotation_deg: float) -> None:
        if min(max_age_s, max_translation_m, max_rotation_deg) < 0:
            raise ValueError("reuse bounds must be non-negative")
        self.max_age_s = max_age_s
        self.max_translation_m = max_translation_m
        self.max_rotation_deg = max_rotation_deg
        self._kept: _Kept[M] | None = None

    def keep(self, rmap: M, pose: F64, stamp_ns: int) -> None:
        """The map of the frame captured at ``stamp_ns`` with camera ``pose``; an older one than the map
        kept (a map that came after a newer one) is ignored."""
        if self._kept is not None and stamp_ns < self._kept.stamp_ns:
            return
        self._kept = _Kept(rmap, np.array(pose, dtype=np.float64), stamp_ns)

    def find(self, pose: F64, stamp_ns: int) -> M | None:
        kept = self._kept
        if kept is None:
            return None
        if abs(stamp_ns - kept.stamp_ns) / 1e9 > self.max_age_s:
            return None
        dt, dr = pose_change(kept.pose, pose)
        if dt > self.max_translation_m or dr > self.max_rotation_deg:
            return None
        return kept.rmap

    def reset(self) -> None:
        self._kept = None
