"""``glareguard deploy soak``: the robot + edge deployment (two namespaces, TLS, real services) run for
a long time at the camera's rate, measuring what drifts.

After start-up and a warm-up, a fresh watcher on the edge (and one on the robot) follows the costmaps
for ``duration_s``; every ``sample_s`` the RSS of every process is sampled. The report gives, per
process, RSS at the start and end of the window and its growth in %, the sequence gaps at the edge
subscriber (every missing number, whether lost on the link or skipped upstream by a busy service:
the services' own skip counters from the monitor's /health are reported beside them) and end-to-end
latency percentiles at the edge and on the robot. The services' counters (from the monitor's
/health) are read at the start and the end of the window and reported as deltas: frames the source
published, costmaps fusion made, and how many of them fusion fused without a reliability map
(``frames_without_reliability``: the reliability service skipped the frame or its map was late), so
a costmap for every frame never hides frames that went without DRM-Net. The host's load average is
recorded before the services start, at the start of the window and at its end.

Pass criteria: zero sequence gaps at the subscriber, RSS growth under 5 % per service,
latency p99 reported. The command reports; it does not hide a failed criterion.
"""

from __future__ import annotations

import contextlib
import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from glareguard.deploy.harness import HarnessOptions, MultiHost, wait_until
from glareguard.deploy.netns import HostPair
from glareguard.extras import require
from glareguard.launch.registry import ROBOT_PIPELINE

# the processes of a two-host deployment: the routers and the registry's robot pipeline and edge monitor
SERVICES = ("robot-router", *reversed(ROBOT_PIPELINE), "edge-router", "monitor")


@dataclass
class SoakOptions:
    duration_s: float = 600.0
    rate_hz: float = 30.0
    warmup_s: float = 20.0
    sample_s: float = 10.0
    glare: str = "L2"
    model: Path | None = None
    rss_growth_limit_pct: float = 5.0


def _rss(h: MultiHost) -> dict[str, int]:
    import psutil

    out = {}
    for name in SERVICES:
        proc = h.procs.get(name)
        if proc is None or not proc.alive():
            continue
        with contextlib.suppress(psutil.Error):  # it exited between the check and the read
            out[name] = int(psutil.Process(proc.popen.pid).memory_info().rss)
    return out


def run_soak(work: Path, opts: SoakOptions, progress: Callable[[float, str], None]) -> dict[str, Any]:
    """Run the soak in ``work`` (configs, logs, stats); returns the report."""
    require("deploy", what="the soak")  # certificates (cryptography), RSS (psutil)
    load_before = _load()
    sets: dict[str, list[str]] = {"fusion": ["reliability_timeout_s=1.0"]}
    if opts.model is not None:
        sets["reliability"] = [f"model_path={opts.model}"]
    with HostPair.create(work / "logs") as pair:
        h = MultiHost(
            pair,
            work,
            HarnessOptions(rate_hz=opts.rate_hz, glare=opts.glare, prerender_frames=60, service_sets=sets),
        )
        h.start_all()
        progress(0.0, "starting services")
        wait_until(
            lambda: h.robot_view(h.edge()).get("seq", {}).get("received", 0) > 10,
            180.0,
            "costmaps at the edge",
        )
        progress(0.0, f"warm-up {opts.warmup_s:.0f} s")
        time.sleep(opts.warmup_s)  # warm-up interval before the measured window
        soak_stats = work / "soak-edge.json"
        rid = h.opts.robot_id
        watcher = h._spawn(
            "soak-watch",
            pair.edge_ns,
            h._glareguard(
                "deploy",
                "watch",
                "--config",
                str(h.configs["edge-viewer"]),
                "--robot",
                rid,
                "--out",
                str(soak_stats),
            ),
        )
        robot_stats = work / "soak-robot.json"
        robot_watcher = h._spawn(
            "soak-robot-watch",
            pair.robot_ns,
            h._glareguard(
                "deploy",
                "watch",
                "--config",
                str(h.configs[f"{rid}-viewer"]),
                "--robot",
                rid,
                "--out",
                str(robot_stats),
            ),
        )
        wait_until(
            lambda: (
                (read := _stats(soak_stats)) is not None
                and read.get("robots", {}).get(rid, {}).get("seq", {}).get("received", 0) > 0
            ),
            30.0,
            "soak watcher",
        )
        rss_series: list[dict[str, Any]] = [{"t_s": 0.0, "rss": _rss(h)}]
        counters_start = _counters(h.edge().get("health") or {})
        load_start = _load()
        t0 = time.monotonic()
        next_sample = t0 + opts.sample_s
        while (elapsed := time.monotonic() - t0) < opts.duration_s:
            progress(elapsed / opts.duration_s, f"soak {elapsed:.0f}/{opts.duration_s:.0f} s")
            if time.monotonic() >= next_sample:
                next_sample += opts.sample_s
                rss_series.append({"t_s": round(elapsed, 1), "rss": _rss(h)})
            time.sleep(0.5)  # sampling cadence of the soak loop
        rss_series.append({"t_s": round(time.monotonic() - t0, 1), "rss": _rss(h)})
        load_end = _load()
        health = h.edge().get("health") or {}
        exited = h.exited()  # before stopping the soak's own watchers, which would count as exits
        watcher.stop()
        robot_watcher.stop()
        edge = (_stats(soak_stats) or {}).get("robots", {}).get(rid, {})
        robot = (_stats(robot_stats) or {}).get("robots", {}).get(rid, {})
    load = {"before_start": load_before, "window_start": load_start, "window_end": load_end}
    return _report(opts, rss_series, edge, robot, health, exited, counters_start, load)


def _load() -> list[float]:
    """The host's 1, 5 and 15 minute load averages."""
    return [round(x, 2) for x in os.getloadavg()]


def _counters(health: dict[str, Any]) -> dict[str, dict[str, int]]:
    return {n: dict(e.get("counters") or {}) for n, e in (health.get("services") or {}).items()}


def _window_counters(
    start: dict[str, dict[str, int]], end: dict[str, dict[str, int]]
) -> dict[str, dict[str, int]]:
    """Per service, counter at the end of the window minus at its start (a restarted service's
    counters start again at 0: then the end value itself)."""
    out: dict[str, dict[str, int]] = {}
    for service, now in end.items():
        before = start.get(service, {})
        out[service] = {
            k: (v - before.get(k, 0)) if v >= before.get(k, 0) else v for k, v in sorted(now.items())
        }
    return out


def _stats(path: Path) -> dict[str, Any] | None:
    from glareguard.deploy.watch import read_stats

    return read_stats(path)


def _report(
    opts: SoakOptions,
    rss_series: list[dict[str, Any]],
    edge: dict[str, Any],
    robot: dict[str, Any],
    health: dict[str, Any],
    exited: dict[str, int | None],
    counters_start: dict[str, dict[str, int]] | None = None,
    load: dict[str, list[float]] | None = None,
) -> dict[str, Any]:
    first, last = rss_series[0]["rss"], rss_series[-1]["rss"]
    rss = {}
    for name, start in first.items():
        end = last.get(name)
        rss[name] = {
            "start_mb": start / 2**20,
            "end_mb": None if end is None else end / 2**20,
            "growth_pct": None if end is None else 100.0 * (end - start) / start,
            "max_mb": max(s["rss"].get(name, 0) for s in rss_series) / 2**20,
        }
    seq = edge.get("seq", {})
    counters = _counters(health)
    window = _window_counters(counters_start or {}, counters)
    fusion = window.get("fusion", {})
    checks = {
        "zero_seq_gaps_at_edge": seq.get("missing") == 0,
        "rss_growth_under_limit": all(
            r["growth_pct"] is not None and r["growth_pct"] < opts.rss_growth_limit_pct for r in rss.values()
        ),
        "no_process_exited": not exited,
    }
    return {
        "definition": (
            "window after warm-up; RSS growth = (end - start) / start per process; seq gaps = costmap "
            "sequence numbers never received by the edge subscriber (lost on the link or skipped upstream: "
            "see service counters); latency = source capture stamp -> arrival (one clock)"
        ),
        "options": {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(opts).items()},
        "checks": checks,
        "edge": {
            "costmaps": seq.get("received"),
            "seq": seq,
            "latency_ms": edge.get("latency_ms"),
            "max_interarrival_s": edge.get("max_interarrival_s"),
            "bytes_per_s": edge.get("bytes_per_s"),
        },
        "robot": {"seq": robot.get("seq"), "latency_ms": robot.get("latency_ms")},
        # Numbers missing at the edge but not on the robot's own subscriber were lost between the hosts;
        # the rest were never published (a busy service skipped the frame; see service_counters).
        # The two watchers start within a second of each other, so this is an estimate.
        "missing_between_hosts_estimate": (
            None
            if robot.get("seq") is None or seq.get("missing") is None
            else int(seq["missing"]) - int(robot["seq"].get("missing", 0))
        ),
        "window": {
            "frames_published": window.get("source", {}).get("frames_out"),
            "costmaps_fused": fusion.get("costmaps_out"),
            "frames_without_reliability": fusion.get("frames_without_reliability"),
            "without_reliability_by_reason": {
                k: v
                for k, v in fusion.items()
                if k
                in (
                    "frames_reliability_skipped",
                    "frames_reliability_late",
                    "fallback_frames",
                    "frames_pending_overflow",
                    "frames_stream_reset",
                )
            },
            "maps_late": fusion.get("maps_late"),
            "reliability_frames_skipped": window.get("reliability", {}).get("frames_skipped"),
            "fusion_frames_overwritten": fusion.get("frames_overwritten"),
        },
        "load_average": load or {},
        "rss": rss,
        "rss_series": rss_series,
        "service_counters": counters,
        "service_counters_window": window,
        "health_at_end": health.get("status"),
        "exited": exited,
    }


def write(path: Path, report: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report, indent=2, default=str) + "\n", encoding="utf-8")
