"""Temporal outlier rejection baseline: librealsense's temporal filter, then validity gating.

Per pixel, as ``temporal_filter::temp_jw_smooth`` in librealsense (src/proc/temporal-filter.cpp):

* current valid, previous valid, |cur - prev| < delta: output = alpha cur + (1 - alpha) prev, which
  also becomes the stored previous value; the history records a valid frame;
* current valid otherwise (no previous, or a jump >= delta, i.e. an edge): output = cur, stored
  previous = cur, the history restarts with only this frame;
* current invalid (0): the history records an invalid frame; if there is a previous value and the
  persistence rule holds, the hole is filled with the previous value (persistence 3, the recommended
  "valid in 2 of the last 4": at least 2 valid among the 4 frames before this one).

Differences, on purpose: it runs on float metres, so delta (20 depth units) is delta / depth_scale
metres (20 mm at scale 1000) and the filtered value is not truncated to an integer depth unit; the
pipeline does not convert to disparity first. Pixels outside the sensor range count as invalid input.
"""

from __future__ import annotations

# numba caches this module's kernels in __pycache__ keyed by file name and source stamp; its payload
# names the module's import path, so the module moving to glareguard.services changed this file too
# (a cache written under the old path would not load).
import numba
import numpy as np
import numpy.typing as npt

F32 = npt.NDArray[np.float32]


@numba.njit(cache=True, nogil=True)
def _temporal_kernel(
    depth: F32,
    last: F32,
    history: npt.NDArray[np.uint8],
    alpha: float,
    delta: float,
    need: int,
    window_mask: int,
    out: F32,
) -> None:
    h, w = depth.shape
    for v in range(h):
        for u in range(w):
            cur = depth[v, u]
            prev = last[v, u]
            hist = history[v, u]
            if cur > 0.0:
                if prev > 0.0 and abs(np.float64(cur) - np.float64(prev)) < delta:
                    val = np.float32(alpha * np.float64(cur) + (1.0 - alpha) * np.float64(prev))
                    out[v, u] = val
                    last[v, u] = val
                    history[v, u] = ((hist << 1) | 1) & 0xFF
                else:
                    out[v, u] = cur
                    last[v, u] = cur
                    history[v, u] = 1
            else:
                out[v, u] = 0.0
                if prev > 0.0:
                    bits = hist & window_mask
                    count = 0
                    while bits:
                        count += bits & 1
                        bits >>= 1
                    if count >= need:
                        out[v, u] = prev
                history[v, u] = (hist << 1) & 0xFF


class TemporalFilter:
    """Stateful per-pixel temporal filter of one image shape; ``apply(depth)`` -> filtered depth."""

    def __init__(
        self,
        shape: tuple[int, int],
        alpha: float = 0.4,
        delta_m: float = 0.02,
        persistence_valid: int = 2,
        persistence_window: int = 4,
    ) -> None:
        self.shape = shape
        self.alpha = alpha
        self.delta_m = delta_m
        self.need = persistence_valid
        self.window_mask = (1 << persistence_window) - 1
        self.last: F32 = np.zeros(shape, np.float32)
        self.history: npt.NDArray[np.uint8] = np.zeros(shape, np.uint8)

    def apply(self, depth_m: F32) -> F32:
        """Filter one frame (float32 (H, W), 0 = invalid); updates the per-pixel state."""
        out = np.empty(self.shape, np.float32)
        _temporal_kernel(
            depth_m, self.last, self.history, self.alpha, self.delta_m, self.need, self.window_mask, out
        )
        return out

    def reset(self) -> None:
        """Forget every pixel's previous value and history."""
        self.last[...] = 0.0
        self.history[...] = 0
