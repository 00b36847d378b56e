"""``glareguard bench sim``: frames per second of rendering + corruption on one core.

Each resolution runs a fresh ``Simulator`` (corridor, glass and window scenes at L2, the costliest
level) along a collision-free trajectory; after warm-up frames (numba compilation is cached on disk),
every ``render`` call is timed: ray casting, RGB shading, blob rendering and the corruption kernel,
i.e. what a consumer of ``SimFrame`` waits for. Every kernel is single-threaded. Wall-clock and
process CPU time are both reported: on a shared machine the CPU time is the better estimate of what
one free core delivers.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from glareguard.bench.host import host_facts
from glareguard.camera import D435_848x480
from glareguard.sim.scenes import SCENES, make_scene
from glareguard.sim.simulator import Simulator
from glareguard.sim.trajectory import make_trajectory


def _load() -> float | None:
    try:
        return float(os.getloadavg()[0])
    except OSError:
        return None


RESOLUTIONS: tuple[tuple[int, int], ...] = ((848, 480), (320, 240))


def run_sim_bench(
    frames: int = 60,
    seed: int = 0,
    glare: str = "L2",
    warmup: int = 3,
    progress: Callable[[], None] | None = None,
) -> dict[str, Any]:
    """Time ``frames`` renders per scene and resolution; returns the JSON-ready result."""
    rows = []
    for width, height in RESOLUTIONS:
        k = D435_848x480 if (width, height) == (848, 480) else D435_848x480.scaled(width, height)
        times: list[float] = []
        cpu: list[float] = []
        for scene_name in SCENES:
            sc = make_scene(scene_name, seed)
            traj = make_trajectory(sc, frames + warmup, seed=seed)
            sim = Simulator(sc, glare, intrinsics=k, seed=seed)
            for i, (x, y, yaw) in enumerate(traj.poses):
                pose = sim.camera_pose(float(x), float(y), float(yaw))
                t0, c0 = time.perf_counter(), time.process_time()
                sim.render(pose)
                dt, dc = time.perf_counter() - t0, time.process_time() - c0
                if i >= warmup:
                    times.append(dt)
                    cpu.append(dc)
                    if progress is not None:
                        progress()
        arr = np.asarray(times) * 1e3
        carr = np.asarray(cpu) * 1e3
        rows.append(
            {
                "resolution": f"{width}x{height}",
                "frames": len(times),
                "median_ms": float(np.median(arr)),
                "p90_ms": float(np.percentile(arr, 90)),
                "mean_ms": float(arr.mean()),
                "fps": float(1e3 / arr.mean()),
                "cpu_median_ms": float(np.median(carr)),
                "cpu_fps": float(1e3 / carr.mean()),
            }
        )
    return {
        "benchmark": "sim",
        "what": "Simulator.render (ray cast + shading + corruption), scenes "
        + ", ".join(SCENES)
        + f", glare {glare}",
        "threads": 1,
        "load_average_1min": _load(),
        "machine": host_facts(),
        "results": rows,
    }
