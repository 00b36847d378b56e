"""``glareguard bench fusion``: per-frame costmap update time of RGF against its numpy reference and peers.

All methods run on the same pre-rendered 848x480 frames (the simulator's corridor scene at glare L2
along a collision-free trajectory), one after another in one process:

* ``rgf``: ``CostmapEngine.update`` with the numba kernel: input checks, window shift, projection,
  binning, rays, EMA, hysteresis, Nav2 inflation and the snapshot copies (the whole service step);
* ``rgf_numpy``: the same update with the plain-numpy reference (identical maps, checked at the end);
* ``open3d_tsdf``: Open3D 0.19 ``ScalableTSDFVolume.integrate`` (voxel 0.05 m, truncation 0.15 m, depth
  truncated at the 10 m sensor range that RGF also consumes), RGBD images prepared outside the timed
  call; ``open3d_tsdf_5m`` the same with depth truncated at the 5 m mark range (less work for Open3D);
* ``octomap``: pyoctomap ``OcTree.insertPointCloud`` (0.05 m, max range 5 m) of the frame's valid points
  in the world frame, subsampled on a pixel stride to about 50k points, on fewer frames (it is slow).

The reliability fed to RGF is an oracle stand-in for DRM-Net output: R = exp(-|D - D*| / sigma(D*)) from
the simulator's clean depth, sigma = 0.01 + 0.005 D*^2 m, 0 for holes; its values only steer which pixels
pass the gate, not the work per pixel. Peers that are not installed are reported as skipped, never
estimated. rgf, rgf_numpy and both Open3D runs are interleaved frame by frame, so other load on the
machine hits them alike (and each one runs with caches its neighbours have disturbed, as in a service
that shares the CPU with inference). Run with OPENBLAS_NUM_THREADS=1 and OMP_NUM_THREADS=1 (the command sets both for its
children and the peer imports); every kernel here is single-threaded.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from glareguard.bench.host import host_facts
from glareguard.camera import D435_848x480, Intrinsics, backproject
from glareguard.errors import InputError
from glareguard.services.fusion.engine import CostmapEngine
from glareguard.services.fusion.settings import FusionSettings

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]
Progress = Callable[[str, int, int], None]


@dataclass(frozen=True)
class BenchFrame:
    """One input frame: rgb uint8 (H, W, 3), depth float32 (H, W) m, reliability float32, pose (4, 4)."""

    rgb: npt.NDArray[np.uint8]
    depth_m: F32
    reliability: F32
    T_world_camera: F64


def oracle_reliability(depth_m: F32, depth_gt_m: F32) -> F32:
    """Stand-in reliability exp(-|D - D*| / (0.01 + 0.005 D*^2)); 0 where D or D* is missing."""
    d = depth_m.astype(np.float64)
    g = depth_gt_m.astype(np.float64)
    sigma = 0.01 + 0.005 * g * g
    r = np.exp(-np.abs(d - g) / sigma)
    r[(d <= 0.0) | (g <= 0.0)] = 0.0
    return r.astype(np.float32)


def make_frames(
    n_frames: int, seed: int = 0, scene: str = "corridor", glare: str = "L2", progress: Progress | None = None
) -> list[BenchFrame]:
    """Render ``n_frames`` deterministic frames with the simulator (848x480)."""
    from glareguard.sim import Simulator, make_scene
    from glareguard.sim.trajectory import make_trajectory

    sc = make_scene(scene, seed)
    sim = Simulator(sc, glare, intrinsics=D435_848x480, seed=seed)
    traj = make_trajectory(sc, n_frames, seed=seed)
    frames: list[BenchFrame] = []
    for i in range(n_frames):
        x, y, yaw = (float(v) for v in traj.poses[i])
        f = sim.render(sim.camera_pose(x, y, yaw))
        frames.append(
            BenchFrame(f.rgb, f.depth_m, oracle_reliability(f.depth_m, f.depth_gt_m), f.T_world_camera)
        )
        if progress:
            progress("render", i + 1, n_frames)
    return frames


def summarize(times_s: Sequence[float]) -> dict[str, float]:
    """median/p99/mean in milliseconds of per-frame times (seconds)."""
    ms = np.asarray(times_s, np.float64) * 1e3
    return {
        "median_ms": float(np.median(ms)),
        "p99_ms": float(np.percentile(ms, 99)),
        "mean_ms": float(ms.mean()),
        "frames": len(ms),
    }


def time_engine(
    frames: Sequence[BenchFrame],
    intrinsics: Intrinsics,
    backend: str,
    settings: FusionSettings | None = None,
    progress: Progress | None = None,
) -> tuple[list[float], CostmapEngine]:
    """Per-frame seconds of ``CostmapEngine.update`` over ``frames`` (after one untimed warm-up engine)."""
    cfg = settings or FusionSettings()
    warm = CostmapEngine(cfg, intrinsics, backend=backend)  # type: ignore[arg-type]
    warm.update(frames[0].depth_m, frames[0].T_world_camera, frames[0].reliability)
    eng = CostmapEngine(cfg, intrinsics, backend=backend)  # type: ignore[arg-type]
    times: list[float] = []
    for i, f in enumerate(frames):
        t0 = time.perf_counter()
        eng.update(f.depth_m, f.T_world_camera, f.reliability)
        times.append(time.perf_counter() - t0)
        if progress:
            progress(f"rgf ({backend})", i + 1, len(frames))
    return times, eng


def world_points(f: BenchFrame, intrinsics: Intrinsics, stride: int, max_range_m: float) -> F64:
    """float64 (N, 3) world points of the valid pixels on a ``stride`` x ``stride`` pixel lattice."""
    # the range gate compares in float64: against a Python float numpy would compare in float32
    x, y, z = backproject(f.depth_m, intrinsics, f.depth_m.astype(np.float64) <= max_range_m, stride)
    # The homogeneous 4x4 product, not camera_to_world: the two agree bit for bit only as far as the
    # BLAS happens to sum in the same order, and these clouds are the octomap peer's input.
    pts = np.stack([x, y, z, np.ones_like(z)], axis=1) @ f.T_world_camera.T
    return np.ascontiguousarray(pts[:, :3])


def time_octomap(
    frames: Sequence[BenchFrame],
    intrinsics: Intrinsics,
    stride: int = 2,
    max_range_m: float = 5.0,
    progress: Progress | None = None,
) -> tuple[list[float], float, str]:
    """Per-frame seconds of OcTree.insertPointCloud and the mean points per frame; ImportError if missing."""
    import pyoctomap

    tree = pyoctomap.OcTree(0.05)
    clouds = [world_points(f, intrinsics, stride, max_range_m) for f in frames]
    times: list[float] = []
    for i, (f, pts) in enumerate(zip(frames, clouds, strict=True)):
        origin = np.ascontiguousarray(f.T_world_camera[:3, 3])
        t0 = time.perf_counter()
        tree.insertPointCloud(pts, origin, max_range_m)
        times.append(time.perf_counter() - t0)
        if progress:
            progress("octomap", i + 1, len(frames))
    version = str(getattr(pyoctomap, "__version__", "unknown"))
    return times, float(np.mean([len(c) for c in clouds])), version


class _EngineStep:
    """Times one ``CostmapEngine.update`` per call (a warm-up engine runs first, untimed)."""

    def __init__(self, frames: Sequence[BenchFrame], intrinsics: Intrinsics, backend: str) -> None:
        cfg = FusionSettings()
        warm = CostmapEngine(cfg, intrinsics, backend=backend)  # type: ignore[arg-type]
        warm.update(frames[0].depth_m, frames[0].T_world_camera, frames[0].reliability)
        self.engine = CostmapEngine(cfg, intrinsics, backend=backend)  # type: ignore[arg-type]
        self.frames = frames

    def __call__(self, i: int) -> float:
        f = self.frames[i]
        t0 = time.perf_counter()
        self.engine.update(f.depth_m, f.T_world_camera, f.reliability)
        return time.perf_counter() - t0


class _Open3DStep:
    """Times one ``ScalableTSDFVolume.integrate`` per call; raises ImportError without open3d."""

    def __init__(self, frames: Sequence[BenchFrame], intrinsics: Intrinsics, depth_trunc_m: float) -> None:
        import open3d as o3d

        self.o3d = o3d
        k = intrinsics
        self.cam = o3d.camera.PinholeCameraIntrinsic(k.width, k.height, k.fx, k.fy, k.cx, k.cy)
        self.rgbds = [
            o3d.geometry.RGBDImage.create_from_color_and_depth(
                o3d.geometry.Image(np.ascontiguousarray(f.rgb)),
                o3d.geometry.Image(np.ascontiguousarray(f.depth_m)),
                depth_scale=1.0,
                depth_trunc=depth_trunc_m,
                convert_rgb_to_intensity=False,
            )
            for f in frames
        ]
        self.extr = [np.linalg.inv(f.T_world_camera) for f in frames]
        self._new_volume().integrate(self.rgbds[0], self.cam, self.extr[0])  # warm-up
        self.volume = self._new_volume()
        self.version = str(o3d.__version__)

    def _new_volume(self) -> Any:
        integ = self.o3d.pipelines.integration
        return integ.ScalableTSDFVolume(
            voxel_length=0.05, sdf_trunc=0.15, color_type=integ.TSDFVolumeColorType.RGB8
        )

    def __call__(self, i: int) -> float:
        t0 = time.perf_counter()
        self.volume.integrate(self.rgbds[i], self.cam, self.extr[i])
        return time.perf_counter() - t0

    def check_not_empty(self) -> None:
        if len(self.volume.extract_point_cloud().points) == 0:
            raise RuntimeError("Open3D integrate produced an empty volume (0.20.x does; use 0.19.0)")


def run_fusion_bench(
    n_frames: int = 100, octomap_frames: int = 10, seed: int = 0, progress: Progress | None = None
) -> dict[str, Any]:
    """Run every method on the same frames; returns the JSON-ready result dict.

    The fast methods run interleaved, frame by frame (rgf, rgf_numpy, open3d 10 m, open3d 5 m on frame
    i, then frame i + 1), so load from other processes affects them alike and the ratios stay fair.
    """
    intr = D435_848x480
    frames = make_frames(n_frames, seed=seed, progress=progress)
    results: dict[str, Any] = {}
    steps: dict[str, Callable[[int], float]] = {}
    rgf = _EngineStep(frames, intr, "numba")
    ref = _EngineStep(frames, intr, "numpy")
    steps["rgf"], steps["rgf_numpy"] = rgf, ref
    # Headline: depth truncated at the sensor range (10 m, Table II), the depth RGF consumes; the 5 m
    # variant (the mark range) is reported beside it so the comparison does not hinge on that choice.
    o3d_steps: dict[str, _Open3DStep] = {}
    for name, trunc in (("open3d_tsdf", FusionSettings().sensor.range_max_m), ("open3d_tsdf_5m", 5.0)):
        try:
            o3d_steps[name] = _Open3DStep(frames, intr, trunc)
            steps[name] = o3d_steps[name]
        except ImportError as exc:
            results[name] = {"skipped": f"open3d not installed ({exc})"}
    times: dict[str, list[float]] = {name: [] for name in steps}
    for i in range(n_frames):
        for name, step in steps.items():
            times[name].append(step(i))
        if progress:
            progress("rgf | rgf_numpy | open3d (interleaved)", i + 1, n_frames)
    results["rgf"] = summarize(times["rgf"])
    results["rgf_numpy"] = summarize(times["rgf_numpy"])
    for name, o3d_step in o3d_steps.items():
        try:
            o3d_step.check_not_empty()
            trunc = 10.0 if name == "open3d_tsdf" else 5.0
            results[name] = {**summarize(times[name]), "version": o3d_step.version, "depth_trunc_m": trunc}
        except RuntimeError as exc:
            results[name] = {"skipped": str(exc)}
    eng_a, eng_b = rgf.engine, ref.engine
    identical = bool(
        np.array_equal(eng_a._p, eng_b._p)
        and np.array_equal(eng_a._state, eng_b._state)
        and np.array_equal(eng_a._costs, eng_b._costs)
    )
    try:
        n_oct = max(1, min(octomap_frames, len(frames)))
        oc_t, pts, oc_version = time_octomap(frames[:n_oct], intr, progress=progress)
        results["octomap"] = {**summarize(oc_t), "points_per_frame": pts, "version": oc_version}
    except ImportError as exc:
        results["octomap"] = {"skipped": f"pyoctomap not installed ({exc})"}
    results = {k: results[k] for k in ("rgf", "rgf_numpy", "open3d_tsdf", "open3d_tsdf_5m", "octomap")}
    out: dict[str, Any] = {"frames": n_frames, "results": results}
    o3d_res = results["open3d_tsdf"]
    rgf_med = results["rgf"]["median_ms"]
    out["rgf_speedup_vs_open3d"] = o3d_res["median_ms"] / rgf_med if "median_ms" in o3d_res else None
    o3d_5 = results["open3d_tsdf_5m"]
    out["rgf_speedup_vs_open3d_5m"] = o3d_5["median_ms"] / rgf_med if "median_ms" in o3d_5 else None
    out["rgf_speedup_vs_numpy"] = results["rgf_numpy"]["median_ms"] / rgf_med
    out["identical_maps_numba_numpy"] = identical
    out["goal"] = {
        "rgf_median_ms_max": 2.5,
        "min_speedup_vs_open3d": 4.0,
        "met": bool(
            rgf_med <= 2.5
            and out["rgf_speedup_vs_open3d"] is not None
            and out["rgf_speedup_vs_open3d"] >= 4.0
        ),
    }
    out["final_map"] = {
        "occupied_cells": int(np.count_nonzero(eng_a._state == 1)),
        "free_cells": int(np.count_nonzero(eng_a._state == 0)),
    }
    out["environment"] = {
        "input": f"simulator corridor L2, seed {seed}, 848x480",
        **host_facts(),
        "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS"),
        "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS"),
        "NUMBA_NUM_THREADS": os.environ.get("NUMBA_NUM_THREADS"),
    }
    return out


def run_stride_bench(
    n_frames: int = 60,
    strides: Sequence[int] = (1, 2, 3, 4),
    seed: int = 0,
    scene: str = "corridor",
    progress: Progress | None = None,
) -> dict[str, Any]:
    """``rgf.pixel_stride``: per-frame update time and the final map against stride 1 (same frames).

    DRM+RGF with the shipped ``rate`` rule and the oracle R (Eq. 1 from the clean depth), so that only
    the stride differs. The strides run interleaved, frame by frame, like ``run_fusion_bench``.
    """
    from glareguard.settings import load_settings
    from glareguard.sim import SCENES

    # refused before any frame is rendered
    if not strides or strides[0] != 1 or any(not 1 <= s <= 8 for s in strides):
        raise InputError(
            f"strides must start with 1 (the reference map) and stay in 1..8, got {list(strides)}"
        )
    if scene not in SCENES:
        raise InputError(f"unknown scene {scene!r}; choose one of {', '.join(SCENES)}")
    intr = D435_848x480
    frames = make_frames(n_frames, seed=seed, scene=scene, progress=progress)
    engines: dict[int, CostmapEngine] = {}
    for s in strides:
        cfg = load_settings(FusionSettings, None, [f"rgf.pixel_stride={s}", "rgf.rule=rate"])
        CostmapEngine(cfg, intr).update(frames[0].depth_m, frames[0].T_world_camera, frames[0].reliability)
        engines[s] = CostmapEngine(cfg, intr)
    times: dict[int, list[float]] = {s: [] for s in strides}
    for i, f in enumerate(frames):
        for s, eng in engines.items():
            t0 = time.perf_counter()
            eng.update(f.depth_m, f.T_world_camera, f.reliability)
            times[s].append(time.perf_counter() - t0)
        if progress:
            progress("rgf per stride (interleaved)", i + 1, n_frames)
    ref = engines[1]
    ref_state, ref_p = ref.grid.layers["state"], ref.grid.layers["p"]
    rows: dict[str, Any] = {}
    for s, eng in engines.items():
        state, p = eng.grid.layers["state"], eng.grid.layers["p"]
        seen = (ref_state != -1) | (state != -1)
        occ_ref, occ = ref_state == 1, state == 1
        rows[str(s)] = {
            **summarize(times[s]),
            "speedup_vs_stride_1": float(np.median(times[1]) / np.median(times[s])),
            "cells_state_differs": int(np.count_nonzero(state != ref_state)),
            "cells_seen": int(np.count_nonzero(seen)),
            "occupied": int(np.count_nonzero(occ)),
            "occupied_lost": int(np.count_nonzero(occ_ref & ~occ)),
            "occupied_added": int(np.count_nonzero(occ & ~occ_ref)),
            "free": int(np.count_nonzero(state == 0)),
            "mean_abs_p_diff_seen": float(np.abs(p[seen].astype(np.float64) - ref_p[seen]).mean())
            if seen.any()
            else 0.0,
        }
    return {
        "frames": n_frames,
        "input": f"simulator {scene} L2, seed {seed}, 848x480, oracle R, rule rate",
        "definitions": {
            "cells_state_differs": "window cells whose hysteresis state (unknown / free / occupied) differs "
            "from stride 1's after the last frame",
            "occupied_lost / occupied_added": "occupied at stride 1 but not at this stride / the reverse",
            "mean_abs_p_diff_seen": "mean |p - p(stride 1)| over cells either map observed",
        },
        "strides": rows,
        "environment": {**host_facts(), "NUMBA_NUM_THREADS": os.environ.get("NUMBA_NUM_THREADS")},
    }
