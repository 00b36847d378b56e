"""The pipeline under CPU load: each overload option of fusion, one after the other under the same load,
scored on the maps it publishes against the simulator's true geometry.

For every option the whole pipeline starts on this host (as ``glareguard up`` does) while ``busy``
processes spin one core each, and runs ``duration_s`` after a warm-up. Measured per option:

- gated share: costmaps fused with a DRM-Net map (their own or a reused one) / costmaps received;
- costmap rate: costmaps received per second; frames without a costmap are the option's drops;
- FOR / obstacle recall (``glareguard.metrics``) of every ``score_every``-th costmap against the scene's
  true occupancy in the robot's window, on the cells the clean (true) depth observes along the same
  pre-rendered trajectory (the evaluation region of ``glareguard.evaluation.region``);
- end-to-end latency p50 / p99 (capture stamp -> costmap received here);
- health: the seconds in which fewer than ``max_ungated_share`` of the costmaps were gated, and in how
  many of them ``/health`` answered 503 (polled 4 times a second).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from rich.console import Console
from rich.table import Table

from glareguard.bench.host import host_facts
from glareguard.bench.pipeline import _pct, free_port

OPTIONS: dict[str, dict[str, list[str]]] = {
    "fuse": {"fusion": ["overload=fuse"]},
    "drop": {"fusion": ["overload=drop"]},
    "reuse": {"fusion": ["overload=reuse"]},
    "fuse+2threads": {"fusion": ["overload=fuse"], "reliability": ["threads=2"]},
    "drop+2threads": {"fusion": ["overload=drop"], "reliability": ["threads=2"]},
    "reuse+2threads": {"fusion": ["overload=reuse"], "reliability": ["threads=2"]},
}


@dataclass(frozen=True)
class Truth:
    """True occupancy of the scene and the cells the clean depth observed, on one world grid."""

    reference: npt.NDArray[np.bool_]
    region: npt.NDArray[np.bool_]
    surface: npt.NDArray[np.bool_]
    origin_xy_m: tuple[float, float]
    resolution_m: float


def build_truth(scene_name: str, glare: str, frames: int, rate_hz: float, fusion_file: Path | None) -> Truth:
    """Render the source's pre-rendered trajectory once more and fuse its true depth on a scene-wide grid."""
    from glareguard.camera import D435_848x480
    from glareguard.launch.service import load_service_settings
    from glareguard.services.fusion.engine import CostmapEngine
    from glareguard.services.source.settings import SimSourceSettings
    from glareguard.sim import Simulator, make_scene
    from glareguard.sim.trajectory import make_trajectory

    cfg = SimSourceSettings(scene=scene_name, glare=glare)
    fusion = load_service_settings("fusion", fusion_file).fusion
    scene = make_scene(cfg.scene, cfg.seed)
    sim = Simulator(
        scene,
        cfg.glare,
        D435_848x480,
        seed=cfg.seed,
        camera_height_m=cfg.camera_height_m,
        camera_pitch_deg=cfg.camera_pitch_deg,
    )
    traj = make_trajectory(scene, frames, seed=cfg.seed, fps=rate_hz, speed_m_s=cfg.speed_m_s)
    res = fusion.grid.resolution_m
    reference, origin = scene.reference_occupancy(res, (fusion.band.z_min_m, fusion.band.z_max_m))
    xmin, ymin, xmax, ymax = scene.outer_bounds_xy_m()
    size = float(np.ceil((max(xmax - xmin, ymax - ymin) + 2.0) / res) * res)
    wide = fusion.model_copy(update={"grid": fusion.grid.model_copy(update={"size_m": size})})
    oracle = CostmapEngine(wide, D435_848x480, "validity_gating", backend="numba")
    centre = ((xmin + xmax) / 2, (ymin + ymax) / 2)
    snap = None
    for x, y, yaw in traj.poses[:frames]:
        f = sim.render(sim.camera_pose(float(x), float(y), float(yaw)))
        snap = oracle.update(f.depth_gt_m, f.T_world_camera, None, robot_xy_m=centre)
    assert snap is not None
    from glareguard import metrics

    shape = (int(reference.shape[0]), int(reference.shape[1]))
    state = metrics.align_grid(snap.state, snap.origin_xy_m, res, origin, shape, -1)
    return Truth(reference, state != -1, state == 1, origin, res)


def score_costmap(
    truth: Truth, costs: npt.NDArray[np.uint8], origin_xy_m: tuple[float, float]
) -> dict[str, float]:
    """FOR and obstacle recall of one costmap inside its own window (see the module docstring)."""
    from glareguard import metrics
    from glareguard.schemas.costcodes import LETHAL_OBSTACLE, NO_INFORMATION

    state = np.where(costs == NO_INFORMATION, -1, np.where(costs == LETHAL_OBSTACLE, 1, 0)).astype(np.int8)
    shape = (int(truth.reference.shape[0]), int(truth.reference.shape[1]))
    aligned = metrics.align_grid(state, origin_xy_m, truth.resolution_m, truth.origin_xy_m, shape, -1)
    window = metrics.align_grid(
        np.ones(state.shape, bool), origin_xy_m, truth.resolution_m, truth.origin_xy_m, shape, False
    ).astype(bool)
    s = np.asarray(aligned, np.int8)
    return {
        "FOR": metrics.false_obstacle_rate(s, truth.reference, truth.region & window),
        "obstacle_recall": metrics.obstacle_recall(s, truth.reference, truth.surface & window),
    }


def health_code(url: str) -> int:
    """HTTP status of ``url`` (``/health``: 200 or 503), 0 when nothing answers."""
    from glareguard.deploy.watch import fetch_health

    return int(fetch_health(url, timeout_s=0.5).get("http_status") or 0)


def run_option(
    name: str,
    overrides: dict[str, list[str]],
    truth: Truth,
    rate_hz: float,
    duration_s: float,
    warmup_s: float,
    prerender: int,
    score_every: int,
    max_ungated_share: float,
    console: Console,
) -> dict[str, Any]:
    from glareguard.bus import BusSettings
    from glareguard.bus.zenoh_transport import ZenohTransport
    from glareguard.launch.supervisor import Supervisor, UpOptions
    from glareguard.schemas import codec, keys
    from glareguard.schemas.messages import Costmap

    router = f"tcp/127.0.0.1:{free_port()}"
    opts = UpOptions(
        robot_id="bench",
        router=router,
        monitor_port=free_port(),
        rate_hz=rate_hz,
        prerender_frames=prerender,
        overrides={k: list(v) for k, v in overrides.items()},
        on_exit="stop",
    )
    rx: list[tuple[float, int, float, bool]] = []  # (arrival mono, seq, e2e ms, gated)
    scores: list[dict[str, float]] = []
    polls: list[tuple[float, int]] = []
    with (
        Supervisor(opts) as sup,
        ZenohTransport(BusSettings(mode="peer", connect=[router], listen=["tcp/127.0.0.1:0"])) as bus,
    ):
        sub = bus.subscribe(keys.costmap("bench"), capacity=4096)
        health_url = f"{sup.monitor_url()}/health"
        t0 = time.monotonic()
        next_poll = t0
        count = 0
        while (now := time.monotonic()) - t0 < warmup_s + duration_s:
            measuring = now - t0 >= warmup_s
            for s in sub.drain():
                cm = codec.decode(s.payload, Costmap)
                if not measuring:
                    continue
                rx.append(
                    (time.monotonic(), cm.header.seq, (s.received_ns - cm.header.stamp_ns) / 1e6, cm.gated)
                )
                count += 1
                if count % score_every == 0:
                    scores.append(score_costmap(truth, cm.costs, cm.origin_xy_m))
            if measuring and now >= next_poll:
                polls.append((now, health_code(health_url)))
                next_poll = now + 0.25
            for svc, code in sup.poll():
                raise RuntimeError(
                    f"{svc} exited with code {code} during the {name} run: {sup.error_line(svc)}"
                )
            time.sleep(0.02)  # drain cadence; samples queue in the subscriber meanwhile
        w0 = t0 + warmup_s
        fusion = sup.heartbeats.get("fusion")
        counters = {} if fusion is None else dict(fusion[0].counters)
    window = duration_s
    gated = [r[3] for r in rx]
    seconds: dict[int, list[bool]] = {}
    for t, _, _, g in rx:
        seconds.setdefault(int(t - w0), []).append(g)
    bad_seconds = [k for k, v in seconds.items() if sum(v) / len(v) < 1.0 - max_ungated_share]
    flagged = [k for k in bad_seconds if any(code == 503 for t, code in polls if w0 + k <= t <= w0 + k + 2.0)]
    for_values = [s["FOR"] for s in scores if np.isfinite(s["FOR"])]
    rec_values = [s["obstacle_recall"] for s in scores if np.isfinite(s["obstacle_recall"])]
    return {
        "option": name,
        "overrides": overrides,
        "window_s": window,
        "costmaps": len(rx),
        "costmap_rate_hz": round(len(rx) / window, 2),
        "gated_share": round(sum(gated) / len(gated), 4) if gated else None,
        "ungated_costmaps": len(gated) - sum(gated),
        "false_obstacle_rate": round(float(np.mean(for_values)), 4) if for_values else None,
        "obstacle_recall": round(float(np.mean(rec_values)), 4) if rec_values else None,
        "scored_costmaps": len(scores),
        "end_to_end_ms": _pct([r[2] for r in rx]),
        "seconds_under_gated_limit": len(bad_seconds),
        "of_them_health_degraded": len(flagged),
        "health_503_share": round(sum(1 for _, c in polls if c == 503) / len(polls), 3) if polls else None,
        "fusion_counters": {
            k: counters.get(k, 0)
            for k in (
                "frames_in",
                "costmaps_out",
                "frames_without_reliability",
                "frames_reused_map",
                "frames_not_fused",
                "frames_ungated",
                "fallback_frames",
            )
        },
    }


def run_overload_bench(
    out: Path,
    options: list[str],
    busy: int,
    rate_hz: float,
    duration_s: float,
    warmup_s: float,
    scene: str,
    glare: str,
    prerender: int,
    score_every: int,
    console: Console,
) -> dict[str, Any]:
    from glareguard.errors import ConfigError
    from glareguard.launch.supervisor import default_config_dir

    unknown = [o for o in options if o not in OPTIONS]
    if unknown:
        raise ConfigError(f"unknown overload options {unknown}; choose from {', '.join(OPTIONS)}")
    cfg_dir = default_config_dir()
    fusion_file = cfg_dir / "fusion.yaml" if cfg_dir is not None else None
    console.print(f"bench overload: building the true map of {scene} ({prerender} frames)")
    truth = build_truth(scene, glare, prerender, rate_hz, fusion_file)
    loops = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(busy)]
    results = []
    try:
        for name in options:
            console.print(f"option {name}: {duration_s:.0f} s at {rate_hz:g} Hz with {busy} busy loop(s)")
            results.append(
                run_option(
                    name,
                    OPTIONS[name],
                    truth,
                    rate_hz,
                    duration_s,
                    warmup_s,
                    prerender,
                    score_every,
                    0.02,
                    console,
                )
            )
    finally:
        for p in loops:
            p.kill()
            p.wait()
    report = {
        "host": host_facts(),
        "load": {"busy_loops": busy, "rate_hz": rate_hz, "scene": scene, "glare": glare},
        "options": results,
        "definitions": __doc__,
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    table = Table(
        title=f"overload options with {busy} busy loop(s) on {os.cpu_count()} cores, {rate_hz:g} Hz source"
    )
    for col in ("option", "gated %", "maps/s", "FOR", "recall", "p50 ms", "p99 ms", "bad s", "503 s"):
        table.add_column(col, justify="right")
    for r in results:
        e = r["end_to_end_ms"]
        table.add_row(
            r["option"],
            "–" if r["gated_share"] is None else f"{100 * r['gated_share']:.1f}",
            f"{r['costmap_rate_hz']:.1f}",
            "–" if r["false_obstacle_rate"] is None else f"{r['false_obstacle_rate']:.4f}",
            "–" if r["obstacle_recall"] is None else f"{r['obstacle_recall']:.3f}",
            "–" if e["p50"] is None else f"{e['p50']:.1f}",
            "–" if e["p99"] is None else f"{e['p99']:.1f}",
            str(r["seconds_under_gated_limit"]),
            str(r["of_them_health_degraded"]),
        )
    console.print(table)
    console.print(
        "bad s: seconds in which fewer than 98 % of the costmaps were gated; 503 s: of them, those in "
        "which /health answered 503 within 2 s"
    )
    console.print(f"wrote {out}")
    return report
