"""Table X on this machine: DRM-Net latency (ONNX Runtime CPU) and costmap update time per frame.

Frames are rendered first (not timed) from a short corridor L2 drive at 848 x 480; then each method's
engine updates on the same frames, and the estimator predicts on them, each timed per frame. Medians.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from glareguard.camera import D435_848x480
from glareguard.services.fusion.engine import CostmapEngine
from glareguard.services.fusion.settings import FusionSettings
from glareguard.sim import Simulator, make_scene


def measure_runtime(model: str | None, frames: int, threads: int = 2) -> dict[str, Any]:
    """{"drm_ms", "methods": {method: {"costmap_ms", "total_ms", "fps"}}, "frames", "threads"}."""
    from glareguard.services.reliability.estimator import ReliabilityEstimator

    scene = make_scene("corridor", 0)
    sim = Simulator(scene, "L2", intrinsics=D435_848x480, seed=0)
    x0, y0 = scene.start_xy_m
    rendered = []
    for i in range(frames):
        T = sim.camera_pose(x0 + 0.05 * i, y0, 0.02 * np.sin(i / 5.0))
        rendered.append((T, sim.render(T)))
    est = ReliabilityEstimator(Path(model) if model else None, threads=threads)
    est.setup()
    drm_t, rels = [], []
    prev = None
    for _, f in rendered:
        t0 = time.perf_counter()
        rels.append(est.predict(f.rgb, f.depth_m, prev))
        drm_t.append(time.perf_counter() - t0)
        prev = f.depth_m
    fs = FusionSettings()  # Table II: the 12 x 12 m rolling window
    out: dict[str, Any] = {
        "frames": frames,
        "threads": threads,
        "drm_ms": 1000 * float(np.median(drm_t[1:])),
        "methods": {},
    }
    for method in ("baseline_tsdf", "validity_gating", "spatial_median", "temporal_rejection", "drm_rgf"):
        eng = CostmapEngine(fs, D435_848x480, method)
        ts = []
        for (T, f), r in zip(rendered, rels, strict=True):
            t0 = time.perf_counter()
            eng.update(f.depth_m, T, r)
            ts.append(time.perf_counter() - t0)
        cm = 1000 * float(np.median(ts[1:]))
        total = cm + (out["drm_ms"] if method == "drm_rgf" else 0.0)
        out["methods"][method] = {"costmap_ms": cm, "total_ms": total, "fps": 1000.0 / total}
    base = out["methods"]["baseline_tsdf"]["total_ms"]
    for m in out["methods"].values():
        m["overhead_pct"] = 100.0 * (m["total_ms"] - base) / base
    return out
