"""What the reliability service's ``frame_stride`` costs in accuracy: open loop, at the camera rate.

The closed-loop evaluation renders one frame per 0.2 s step and holds it for six camera frames, so a
map one camera frame old has no analogue there. This bench renders 30 FPS sequences instead
(``make_trajectory``: 0.5 m/s, turns up to 0.8 rad/s), runs DRM-Net on every frame, and replays each
sequence once per stride k through the fusion engine, exactly as the services would on an unloaded
host: frame t is gated by the map of frame c = k floor(t / k) when the camera moved at most the fusion
service's reuse bounds (``FusionServiceSettings``: age, translation, rotation) between c and t, and is
not fused otherwise (the default ``overload: reuse`` finds the same map and refuses it).

Per stride it reports

* pixels: AUPRC and best F1 of 1 - R_used against the corrupted pixels of frame t (Table III's rule,
  ``metrics.corrupted_mask``), on one random sample of pixels per frame shared by every stride, over
  the frames the stride fused, next to stride 1's on the same frames (a paired comparison);
* maps: FOR / FSR / obstacle recall of the final map against the scene's reference occupancy in the
  region the clean depth observed (the evaluation's own scoring, ``evaluation.scores``), cells whose
  state differs from stride 1's, and occupied cells lost / added;
* frames not fused (a covered frame beyond the reuse bounds) and the share of frames DRM-Net ran on.

Every stride sees the same frames and the same R; only which R gates which frame differs.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from glareguard import metrics
from glareguard.bench.host import host_facts
from glareguard.camera import D435_848x480, Intrinsics
from glareguard.errors import InputError

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]
Progress = Callable[[str, int, int], None]
FPS = 30.0


@dataclass(frozen=True)
class _Frame:
    rgb: npt.NDArray[np.uint8]
    depth_m: F32
    depth_gt_m: F32
    T_world_camera: F64
    stamp_ns: int


def covering_frame(t: int, stride: int) -> int:
    """The frame whose map gates frame ``t``: the service computes frames 0, k, 2k, ... of a camera."""
    if t < 0 or stride < 1:
        raise InputError(f"need t >= 0 and stride >= 1, got t={t}, stride={stride}")
    return (t // stride) * stride


def _render(scene_name: str, seed: int, n_frames: int, intr: Intrinsics) -> tuple[Any, list[_Frame]]:
    from glareguard.sim import Simulator, make_scene
    from glareguard.sim.trajectory import make_trajectory

    scene = make_scene(scene_name, seed)
    sim = Simulator(scene, "L2", intrinsics=intr, seed=seed)
    traj = make_trajectory(scene, n_frames, seed=seed, fps=FPS)
    out = []
    for i in range(n_frames):
        x, y, yaw = (float(v) for v in traj.poses[i])
        f = sim.render(sim.camera_pose(x, y, yaw))
        out.append(_Frame(f.rgb, f.depth_m, f.depth_gt_m, f.T_world_camera, int(i * 1e9 / FPS)))
    return scene, out


def run_stride_accuracy_bench(
    strides: Sequence[int] = (1, 2, 3),
    scenes: Sequence[str] = ("corridor", "glass", "window"),
    seeds: Sequence[int] = (0, 1),
    n_frames: int = 150,
    model: str = "drm_net",
    sample_every: int = 64,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Accuracy of gating with the map of an earlier frame, per stride (see the module docstring)."""
    from glareguard.evaluation.perception import scene_fusion_settings
    from glareguard.evaluation.region import align
    from glareguard.evaluation.scores import costmap_scores
    from glareguard.services.fusion.engine import CostmapEngine
    from glareguard.services.fusion.node_settings import FusionServiceSettings
    from glareguard.services.fusion.reuse import MapReuse
    from glareguard.services.fusion.settings import FusionSettings
    from glareguard.services.reliability.estimator import ReliabilityEstimator
    from glareguard.services.reliability.model_file import shipped_model_path
    from glareguard.settings import load_settings
    from glareguard.sim import SCENES

    if not strides or strides[0] != 1 or any(not 1 <= s <= 8 for s in strides):
        raise InputError(f"strides must start with 1 (the reference) and stay in 1..8, got {list(strides)}")
    bad = [s for s in scenes if s not in SCENES]
    if bad:
        raise InputError(f"unknown scene(s) {bad}; choose among {', '.join(SCENES)}")
    if n_frames < 2 or sample_every < 1:
        raise InputError("n_frames must be >= 2 and sample_every >= 1")
    svc = FusionServiceSettings()
    bounds = (svc.reuse_max_age_s, svc.reuse_max_translation_m, svc.reuse_max_rotation_deg)
    est = ReliabilityEstimator(shipped_model_path(model), threads=1)
    est.setup()
    intr = D435_848x480
    scores: dict[int, list[F32]] = {s: [] for s in strides}
    used: dict[int, list[bool]] = {s: [] for s in strides}
    labels: list[npt.NDArray[np.bool_]] = []
    per_seq: list[dict[str, Any]] = []
    not_fused = {s: 0 for s in strides}
    total_frames = 0
    jobs = [(sc, sd) for sc in scenes for sd in seeds]
    for j, (scene_name, seed) in enumerate(jobs):
        scene, frames = _render(scene_name, seed, n_frames, intr)
        rel: list[F32] = []
        prev: F32 | None = None
        for f in frames:
            rel.append(est.predict(f.rgb, f.depth_m, prev))
            prev = f.depth_m
        rng = np.random.default_rng([seed, j])
        base = load_settings(FusionSettings, None, ["rgf.rule=rate"])
        fs, centre = scene_fusion_settings(base, scene)
        oracle = CostmapEngine(fs, intr, "validity_gating")
        engines = {s: CostmapEngine(fs, intr, "drm_rgf", rule="rate") for s in strides}
        # the fusion service's own reuse rule, one per stride as one per camera stream there
        reuse = {s: MapReuse[int](*bounds) for s in strides}
        for t, f in enumerate(frames):
            corrupted, evaluable = metrics.corrupted_mask(f.depth_m, f.depth_gt_m)
            idx = np.flatnonzero(evaluable.ravel())
            pick = rng.choice(idx, size=max(1, idx.size // sample_every), replace=False) if idx.size else idx
            labels.append(corrupted.ravel()[pick])
            oracle.update(f.depth_gt_m, f.T_world_camera, None, robot_xy_m=centre)
            for s, eng in engines.items():
                c = covering_frame(t, s)
                if c == t:
                    reuse[s].keep(c, f.T_world_camera, f.stamp_ns)
                usable = c == t or reuse[s].find(f.T_world_camera, f.stamp_ns) is not None
                scores[s].append((1.0 - rel[c].ravel()[pick]).astype(np.float32))
                used[s].append(usable)
                if usable:
                    eng.update(f.depth_m, f.T_world_camera, rel[c], robot_xy_m=centre)
                else:
                    not_fused[s] += 1
            if progress:
                progress(f"{scene_name} seed {seed} ({j + 1}/{len(jobs)})", t + 1, n_frames)
        total_frames += len(frames)
        ref_occ, ref_origin = scene.reference_occupancy(
            resolution_m=fs.grid.resolution_m, z_band_m=(fs.band.z_min_m, fs.band.z_max_m)
        )
        osnap_state = oracle.grid.layers["state"].astype(np.int8, copy=False)
        osnap_origin = oracle.grid.origin_xy_m
        rows: dict[str, Any] = {}
        ref_state = engines[1].grid.layers["state"]
        for s, eng in engines.items():
            state = eng.grid.layers["state"].astype(np.int8, copy=False)
            maps = align(
                state,
                eng.grid.origin_xy_m,
                osnap_state,
                osnap_origin,
                ref_occ,
                ref_origin,
                fs.grid.resolution_m,
            )
            sc = costmap_scores(maps.state, maps.reference, maps.region, maps.surface)
            rows[str(s)] = {
                "FOR": sc["FOR"],
                "FSR": sc["FSR"],
                "obstacle_recall": sc["obstacle_recall"],
                "cells_state_differs": int(np.count_nonzero(state != ref_state)),
                "occupied": int(np.count_nonzero(state == 1)),
                "occupied_lost": int(np.count_nonzero((ref_state == 1) & (state != 1))),
                "occupied_added": int(np.count_nonzero((state == 1) & (ref_state != 1))),
            }
        per_seq.append({"scene": scene_name, "seed": seed, "frames": len(frames), "strides": rows})
    summary: dict[str, Any] = {}
    for s in strides:
        keep = [i for i, u in enumerate(used[s]) if u]
        lab = np.concatenate([labels[i] for i in keep])
        sc_s = np.concatenate([scores[s][i] for i in keep])
        sc_1 = np.concatenate([scores[1][i] for i in keep])
        seqs = [p["strides"][str(s)] for p in per_seq]
        summary[str(s)] = {
            "auprc": metrics.auprc(sc_s, lab),
            "auprc_stride_1_same_frames": metrics.auprc(sc_1, lab),
            "best_f1": metrics.best_f1(sc_s, lab)[0],
            "best_f1_stride_1_same_frames": metrics.best_f1(sc_1, lab)[0],
            "drm_share_of_frames": sum(len(range(0, n_frames, s)) for _ in jobs) / total_frames,
            "frames_not_fused": not_fused[s],
            "FOR_mean": float(np.mean([r["FOR"] for r in seqs])),
            "FSR_mean": float(np.mean([r["FSR"] for r in seqs])),
            "obstacle_recall_mean": float(np.mean([r["obstacle_recall"] for r in seqs])),
            "occupied": int(sum(r["occupied"] for r in seqs)),
            "occupied_lost": int(sum(r["occupied_lost"] for r in seqs)),
            "occupied_added": int(sum(r["occupied_added"] for r in seqs)),
            "cells_state_differs": int(sum(r["cells_state_differs"] for r in seqs)),
        }
    return {
        "input": f"simulator L2, 848x480 at {FPS:g} FPS, scenes {list(scenes)}, seeds {list(seeds)}, "
        f"{n_frames} frames each, model {model}, fusion rule rate",
        "reuse_bounds": {
            "max_age_s": bounds[0],
            "max_translation_m": bounds[1],
            "max_rotation_deg": bounds[2],
        },
        "definitions": {
            "auprc / best_f1": "1 - R of the map that gates frame t against frame t's corrupted pixels "
            "(metrics.corrupted_mask), one pixel sample per frame shared by all strides, over the frames "
            "this stride fused; *_stride_1_same_frames: frame t's own map on those same frames",
            "FOR / FSR / obstacle_recall": "evaluation.scores.costmap_scores of the final map "
            "(mean over sequences)",
            "occupied_lost / occupied_added / cells_state_differs": "final maps against stride 1's, summed "
            "over sequences",
            "frames_not_fused": "covered frames beyond the reuse bounds",
        },
        "strides": summary,
        "sequences": per_seq,
        "environment": host_facts(),
    }
