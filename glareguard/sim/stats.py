"""Calibration statistics of the simulator against Table III, plus the phantom-obstacle sanity check.

Phantom-obstacle seeds: floor pixels (true surface at z ~ 0) whose *measured* 3-D point lands in the
obstacle height band [0.1, 2.0] m; reported per frame, raw and after a 5x5 median of the depth image
(the spatial-median baseline), to show how much of it a median removes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from scipy.ndimage import median_filter

from glareguard import metrics
from glareguard.camera import D435_848x480, Intrinsics, backproject
from glareguard.sim.sequence import simulate_sequence

TARGETS: dict[str, dict[str, float]] = {
    "L0": {"hole_rate": 0.012, "spike_rate": 0.005, "rmse_m": 0.022},
    "L1": {"hole_rate": 0.185, "spike_rate": 0.094, "rmse_m": 0.185},
    "L2": {"hole_rate": 0.452, "spike_rate": 0.276, "rmse_m": 0.840},
}
BAND_M = (0.1, 2.0)


@dataclass
class CellStats:
    """Pooled statistics of one (scene, level)."""

    depth: metrics.DepthStats = field(default_factory=lambda: metrics.EMPTY_DEPTH_STATS)
    floor_px: int = 0
    phantom_px: int = 0
    phantom_median_px: int = 0
    frames: int = 0

    def __add__(self, o: CellStats) -> CellStats:
        return CellStats(
            self.depth + o.depth,
            self.floor_px + o.floor_px,
            self.phantom_px + o.phantom_px,
            self.phantom_median_px + o.phantom_median_px,
            self.frames + o.frames,
        )

    @property
    def phantom_rate(self) -> float:
        return self.phantom_px / self.floor_px if self.floor_px else float("nan")

    @property
    def phantom_median_rate(self) -> float:
        return self.phantom_median_px / self.floor_px if self.floor_px else float("nan")


def world_z(
    depth_m: npt.NDArray[np.float32], T: npt.NDArray[np.float64], k: Intrinsics
) -> npt.NDArray[np.float64]:
    """World height of every pixel's back-projected point (NaN where depth is 0)."""
    xc, yc, d = backproject(depth_m, k)
    out = np.full(depth_m.shape, np.nan)
    # The height row term by term, not camera_to_world: BLAS's 3x3 product rounds about one height in
    # ten differently from this sum, which would move pixels across the floor and band thresholds.
    out[depth_m > 0] = T[2, 0] * xc + T[2, 1] * yc + T[2, 2] * d + T[2, 3]
    return out


def run_stats(
    scene: str,
    glare: str,
    n_frames: int,
    seed: int,
    sequences: int = 1,
    progress: Callable[[], None] | None = None,
    intrinsics: Intrinsics = D435_848x480,
) -> CellStats:
    """Pool ``sequences`` sequences (seeds ``seed .. seed + sequences - 1``) of ``n_frames`` frames."""
    total = CellStats()
    k = intrinsics
    for s in range(seed, seed + sequences):
        for _, f in simulate_sequence(scene, glare, n_frames, seed=s, intrinsics=k):
            ds = metrics.depth_corruption_stats(f.depth_m, f.depth_gt_m)
            zg = world_z(f.depth_gt_m, f.T_world_camera, k)
            floor = np.abs(np.nan_to_num(zg, nan=9.0)) < 0.02
            zm = world_z(f.depth_m, f.T_world_camera, k)
            ph = floor & (zm >= BAND_M[0]) & (zm <= BAND_M[1])
            med = median_filter(f.depth_m, size=5, mode="nearest")
            zmed = world_z(med, f.T_world_camera, k)
            phm = floor & (zmed >= BAND_M[0]) & (zmed <= BAND_M[1])
            total = total + CellStats(ds, int(floor.sum()), int(ph.sum()), int(phm.sum()), 1)
            if progress is not None:
                progress()
    return total
