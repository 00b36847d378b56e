"""``glareguard eval --dataset DIR...``: costmap-level metrics on TUM-layout recordings with ``map.yaml``.

For each recording and each of the five methods the frames are fused in order (open loop: the recorded
trajectory) into a window covering the reference map; the final hysteresis layer is scored against the
map with FOR / FSR / obstacle recall. The evaluation region is what the clean depth (``depth_gt/``)
observes when the recording has it, else the map's known cells. Table III's columns (accepted-evidence
hole / spike / RMSE) need ``depth_gt/`` and are n/a without it. Frames without a pose are skipped.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from rich.progress import Progress

from glareguard import metrics
from glareguard.errors import RecordingError
from glareguard.evaluation.evaluate import resolve_model
from glareguard.evaluation.paper import METHOD_LABELS
from glareguard.evaluation.perception import EvidenceStats
from glareguard.evaluation.plan import TABLE_V_METHODS
from glareguard.evaluation.report import definitions
from glareguard.evaluation.runner import json_safe
from glareguard.recording import Recording, read_recording
from glareguard.services.fusion.engine import CostmapEngine
from glareguard.services.fusion.settings import FusionSettings, GridSettings


def open_scored_recording(path: Path) -> Recording:
    """The recording at ``path``, refused (``RecordingError``) unless it has a reference ``map.yaml``."""
    rec = read_recording(path)
    if rec.reference_map is None:
        raise RecordingError(f"recording {path} has no map.yaml (reference occupancy); --dataset needs one")
    return rec


def evaluate_recording(
    path: Path, estimator: Any, progress: Progress | None = None, rec: Recording | None = None
) -> list[dict[str, Any]]:
    """One row per method for the recording at ``path`` (``rec``: that recording, already opened)."""
    rec = rec if rec is not None else open_scored_recording(path)
    ref = rec.reference_map
    assert ref is not None  # open_scored_recording refuses recordings without a map
    res = ref.resolution_m
    rows, cols = ref.occupied.shape
    side = math.ceil((max(rows, cols) * res + 2.0) / res) * res
    centre = (ref.origin_xy_m[0] + cols * res / 2.0, ref.origin_xy_m[1] + rows * res / 2.0)
    fs = FusionSettings(grid=GridSettings(size_m=side, resolution_m=res))
    k = rec.intrinsics
    out: list[dict[str, Any]] = []
    task = progress.add_task(f"{path.name}", total=len(rec) * len(TABLE_V_METHODS)) if progress else None
    for method in TABLE_V_METHODS:
        eng = CostmapEngine(fs, k, method)
        oracle = CostmapEngine(fs, k, "validity_gating") if rec.has_depth_gt else None
        stats = EvidenceStats()
        prev = None
        used = 0
        for i in range(len(rec)):
            fr = rec.frame(i)
            if progress is not None and task is not None:
                progress.advance(task)
            if fr.T_world_camera is None:
                continue
            rel = estimator.predict(fr.rgb, fr.depth_m, prev) if method == "drm_rgf" else None
            prev = fr.depth_m
            snap = eng.update(fr.depth_m, fr.T_world_camera, rel, robot_xy_m=centre)
            used += 1
            if oracle is not None and fr.depth_gt_m is not None:
                osnap = oracle.update(fr.depth_gt_m, fr.T_world_camera, None, robot_xy_m=centre)
                stats.add(eng.last_accepted_depth_m, fr.depth_gt_m)
        if used == 0:
            raise RecordingError(
                f"recording {path} has no frame with a pose (groundtruth.txt); nothing to fuse"
            )
        shape = (rows, cols)
        state = metrics.align_grid(snap.state, snap.origin_xy_m, res, ref.origin_xy_m, shape, -1)
        if oracle is not None:
            region = metrics.align_grid(osnap.state, osnap.origin_xy_m, res, ref.origin_xy_m, shape, -1) != -1
        else:
            region = np.ones(shape, bool) if ref.known is None else np.asarray(ref.known, bool)
        ev = stats.summary() if stats.stats.n_ref else {"hole_rate": None, "spike_rate": None, "rmse_m": None}
        out.append(
            {
                "recording": str(path),
                "method": method,
                "frames": used,
                "FOR": metrics.false_obstacle_rate(state, ref.occupied, region),
                "FSR": metrics.free_space_recall(state, ref.occupied, region),
                "obstacle_recall": metrics.obstacle_recall(state, ref.occupied, region),
                **ev,
            }
        )
    return out


def run_dataset_evaluation(
    paths: list[Path], out_dir: Path, model: Path | None, command: str
) -> dict[str, Any]:
    """Score every recording, write ``results.json`` and ``report.md`` into ``out_dir``.

    Every recording and the model are opened, and ``out_dir`` created, before the first one is scored,
    so a bad input fails at once; ``RecordingError`` names the recording or output path at fault.
    """
    from glareguard.services.reliability.estimator import ReliabilityEstimator

    recs = [(Path(p), open_scored_recording(Path(p))) for p in paths]
    est = ReliabilityEstimator(resolve_model(model), threads=2)
    est.setup()
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RecordingError(f"cannot create output folder {out_dir}: {exc.strerror or exc}") from exc
    rows: list[dict[str, Any]] = []
    with Progress() as progress:
        for p, rec in recs:
            rows += evaluate_recording(p, est, progress, rec)
    results: dict[str, Any] = json_safe(
        {"mode": "dataset", "model": {"model_id": est.model_id, "tau_r": est.tau_r}, "rows": rows}
    )
    lines = [
        "# glareguard evaluation report — recordings",
        "",
        f"Made by: `{command}`",
        "",
        "| Recording | Method | Frames | FOR ↓ | FSR ↑ | Obstacle recall ↑ | Hole (%) ↓ | Spike (%) ↓ | RMSE (m) ↓ |",
        "|---|---|---|---|---|---|---|---|---|",
    ]

    def f(v: Any, d: int) -> str:
        return "n/a" if v is None else f"{v:.{d}f}"

    for r in results["rows"]:
        lines.append(
            f"| {r['recording']} | {METHOD_LABELS[r['method']]} | {r['frames']} | {f(r['FOR'], 3)} | {f(r['FSR'], 3)} | "
            f"{f(r['obstacle_recall'], 3)} | {f(r['hole_rate'], 1)} | {f(r['spike_rate'], 1)} | {f(r['rmse_m'], 3)} |"
        )
    lines += ["", *definitions()]
    for name, text in (("results.json", json.dumps(results, indent=1)), ("report.md", "\n".join(lines))):
        try:
            (out_dir / name).write_text(text, encoding="utf-8")
        except OSError as exc:
            raise RecordingError(f"cannot write {out_dir / name}: {exc.strerror or exc}") from exc
    return results
