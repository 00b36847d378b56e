"""The whole pipeline on this host: end-to-end latency, drops and CPU share per service, then the highest
sustained frame rate.

Definitions (printed into the report):

- end-to-end latency: source capture stamp (host wall clock when the frame is published) -> the costmap
  of that frame received by a subscriber in this (separate) process over Zenoh.
- dropped frames: frames the source published during the measured window for which no costmap arrived
  (fusion's overload policy does not fuse a frame that has no reliability map within its bounds).
- ungated costmaps: costmaps fused without the reliability gate (``gated: false``: in fallback, or with
  the ``fuse`` overload option); the gated share is the rest over all costmaps received.
- CPU share: CPU seconds (user + system, all threads) each process used over the window divided by the
  window's wall time; 1.0 = one core fully busy. The host has ``cpu_count`` cores.
- sustained: at a rate the pipeline drops or fuses ungated at most 1 % of frames, none are
  fused in fallback, and the source keeps >= 97 % of its schedule.

``--cameras 1,2,3,4`` (``run_cameras_bench``) runs a simulated rig of each size instead (the first N of
front, left, right, rear, each camera at the rate), once quiet and once with one core taken by a busy
loop, and reports the same figures per run; a frame is a camera's frame (its ``camera_id`` and seq),
and ``gated_of_frames`` is the share of published frames whose costmap was fused with a reliability
map (its own or a reused one).
"""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from glareguard.bench.host import host_facts

DEFINITIONS = {
    "end_to_end_ms": "source capture stamp -> costmap received by a subscriber in another process over Zenoh",
    "dropped": "frames published in the window without a costmap received for them",
    "costmaps_ungated": "costmaps fused without the reliability gate (gated: false)",
    "gated_share": "gated costmaps / costmaps received",
    "own_map_share": "costmaps gated by their own frame's reliability map / costmaps received (the rest "
    "of the gated ones reused another frame's map: fusion's overload rule, or the map covering them "
    "when the reliability service runs with frame_stride > 1)",
    "cpu_share": "process CPU seconds (user+system, all threads) / window wall seconds; 1.0 = one core",
    "sustained": "dropped + ungated costmaps <= 1 %, no fallback costmaps, source achieved "
    ">= 97 % of the target rate",
    "frame": "one camera's frame: (camera_id, seq); a rig of N cameras publishes N frames per period",
    "gated_of_frames": "costmaps fused with a reliability map (own or reused) / frames published",
    "cpu_total": "sum of the services' CPU shares (source, reliability, fusion, monitor)",
}


def _pct(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"p50": None, "p95": None, "p99": None, "mean": None, "max": None, "count": 0}
    arr = np.asarray(values, dtype=np.float64)
    p50, p95, p99 = np.percentile(arr, [50, 95, 99])
    return {
        "p50": round(float(p50), 3),
        "p95": round(float(p95), 3),
        "p99": round(float(p99), 3),
        "mean": round(float(arr.mean()), 3),
        "max": round(float(arr.max()), 3),
        "count": int(arr.size),
    }


def _cpu_seconds(pid: int) -> float:
    import psutil

    try:
        t = psutil.Process(pid).cpu_times()
    except (psutil.NoSuchProcess, psutil.AccessDenied):
        return float("nan")
    return float(t.user + t.system)


def _source_frames_out(sup: Any, timeout_s: float = 5.0) -> int | None:
    """The source's final frames_out (its 'stopping' heartbeat), i.e. seqs 0..N-1 were published."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        sup.poll()
        seen = sup.heartbeats.get("source")
        if seen is not None and seen[0].state == "stopping":
            return int(seen[0].counters.get("frames_out", 0))
        time.sleep(0.05)  # polling interval of a deadline loop
    return None


def _published_per_camera(n_out: int, cameras: tuple[str, ...]) -> dict[str, int]:
    """Frames each camera published when the source published ``n_out`` in all: it hands them out
    camera after camera, one instant at a time, so the first ``n_out % N`` cameras have one more."""
    whole, extra = divmod(n_out, len(cameras))
    return {c: whole + (1 if i < extra else 0) for i, c in enumerate(cameras)}


def measure(
    sup: Any,
    sub: Any,
    rate_hz: float,
    duration_s: float,
    warmup_s: float,
    console: Console,
    cameras: tuple[str, ...] = ("front",),
) -> dict[str, Any]:
    """Let the (already started) source run ``warmup_s``, measure ``duration_s``, then stop the source."""
    from rich.progress import Progress

    from glareguard.schemas import codec
    from glareguard.schemas.messages import Costmap

    names = [n for n in sup.opts.services if n in sup.children]
    rx: list[tuple[tuple[str, int], float, bool, dict[str, float], bool, bool]] = []

    def take() -> None:
        for s in sub.drain():
            cm = codec.decode(s.payload, Costmap)
            rx.append(
                (
                    (cm.camera_id, cm.header.seq),
                    (s.received_ns - cm.header.stamp_ns) / 1e6,
                    cm.fallback,
                    cm.header.timings_ms,
                    not cm.gated,
                    cm.reliability_seq == cm.header.seq,
                )
            )

    with Progress(console=console, transient=True) as progress:
        task = progress.add_task(f"{rate_hz:g} Hz warm-up", total=warmup_s)
        t0 = time.monotonic()
        while (el := time.monotonic() - t0) < warmup_s:
            take()
            sup.poll()
            progress.update(task, completed=el)
            time.sleep(0.1)  # progress cadence; samples queue in the subscriber meanwhile
        take()
        rx.clear()
        sup.poll()
        rel0 = sup.heartbeats.get("reliability")
        skipped0 = int(rel0[0].counters.get("frames_skipped", 0)) if rel0 else 0
        late0 = (
            int(sup.heartbeats["source"][0].counters.get("late_frames", 0))
            if "source" in sup.heartbeats
            else 0
        )
        cpu0 = {n: _cpu_seconds(sup.children[n].proc.pid) for n in names}
        cpu0["bench+router"] = _cpu_seconds(os.getpid())
        w0 = time.monotonic()
        wall0_ns = time.time_ns()
        load0 = round(os.getloadavg()[0], 2)
        task = progress.add_task(f"{rate_hz:g} Hz measuring", total=duration_s)
        while (el := time.monotonic() - w0) < duration_s:
            take()
            sup.poll()
            progress.update(task, completed=el)
            time.sleep(0.1)  # progress cadence
        wall = time.monotonic() - w0
        cpu1 = {n: _cpu_seconds(sup.children[n].proc.pid) for n in names}
        cpu1["bench+router"] = _cpu_seconds(os.getpid())
        sup.poll()
        rel1 = sup.heartbeats.get("reliability")
        skipped1 = int(rel1[0].counters.get("frames_skipped", 0)) if rel1 else 0
        late1 = (
            int(sup.heartbeats["source"][0].counters.get("late_frames", 0))
            if "source" in sup.heartbeats
            else 0
        )
        sup.kill("source", signal.SIGTERM)
        n_out = _source_frames_out(sup)
        drain_until = time.monotonic() + 1.0
        while time.monotonic() < drain_until:  # let in-flight costmaps arrive
            take()
            time.sleep(0.05)
        take()
    in_window = rx
    # per camera: the frames from its first costmap in the window to the end of its published ones
    first = {c: min((r[0][1] for r in in_window if r[0][0] == c), default=0) for c in cameras}
    expected = (
        sum(n - first[c] for c, n in _published_per_camera(n_out, cameras).items())
        if n_out is not None
        else None
    )
    got_seqs = {r[0] for r in in_window}
    dropped = (expected - len(got_seqs)) if expected is not None else None
    stages: dict[str, list[float]] = {}
    for r in in_window:
        for k, v in r[3].items():
            stages.setdefault(k, []).append(v)
    published_rate = (expected / (wall + 1e-9)) if expected else 0.0
    without_reliability = len({r[0] for r in in_window if r[4]})
    n_got = len({r[0] for r in in_window})
    cpu_share = {n: round((cpu1[n] - cpu0[n]) / wall, 3) for n in cpu1}
    result = {
        "rate_hz": rate_hz,
        "cameras": list(cameras),
        "window_s": round(wall, 3),
        "wall_clock_start_ns": wall0_ns,
        "frames_published": expected,
        "costmaps_received": len(got_seqs),
        "dropped": dropped,
        "drop_rate": round(dropped / expected, 5) if expected and dropped is not None else None,
        "fallback_costmaps": sum(1 for r in in_window if r[2]),
        "costmaps_ungated": without_reliability,
        "gated_share": round(1.0 - without_reliability / n_got, 5) if n_got else None,
        "own_map_share": round(len({r[0] for r in in_window if r[5]}) / n_got, 5) if n_got else None,
        "gated_of_frames": round((n_got - without_reliability) / expected, 5) if expected else None,
        "reliability_skipped": skipped1 - skipped0,
        "source_late_frames": late1 - late0,
        "source_achieved_hz": round(published_rate, 2),
        "costmap_rate_hz": round(len(got_seqs) / (wall + 1e-9), 2),
        "load_average_1min_before_after": [load0, round(os.getloadavg()[0], 2)],
        "end_to_end_ms": _pct([r[1] for r in in_window]),
        "stages_ms": {k: _pct(v) for k, v in sorted(stages.items())},
        "cpu_share": cpu_share,
        "cpu_total": round(sum(v for n, v in cpu_share.items() if n in names), 3),
    }
    result["sustained"] = bool(
        expected
        and dropped is not None
        and dropped + without_reliability <= 0.01 * expected
        and result["fallback_costmaps"] == 0
        and published_rate >= 0.97 * rate_hz * len(cameras)
    )
    return result


def _wait_ready(sup: Any, sub: Any, timeout_s: float) -> None:
    """Until a non-fallback costmap arrives (all services up, reliability flowing)."""
    from glareguard.errors import ServiceError
    from glareguard.schemas import codec
    from glareguard.schemas.messages import Costmap

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for name, code in sup.poll():
            raise ServiceError(f"service {name} exited: {sup.exit_reason(name, code)}")
        s = sub.recv(timeout_s=0.2)
        if s is not None and codec.decode(s.payload, Costmap).gated:
            return
    raise ServiceError(f"the pipeline did not produce a drm_rgf costmap within {timeout_s:.0f} s")


def run_pipeline_bench(
    out: Path,
    rate_hz: float,
    duration_s: float,
    ramp_rates: list[float],
    ramp_duration_s: float,
    warmup_s: float,
    router: str | None,
    console: Console,
    overrides: dict[str, list[str]] | None = None,
    prerender_frames: int = 60,
) -> dict[str, Any]:
    from glareguard.bus import BusSettings
    from glareguard.bus.zenoh_transport import ZenohTransport
    from glareguard.extras import require
    from glareguard.launch.supervisor import Supervisor, UpOptions
    from glareguard.schemas import keys

    require("bench", what="the pipeline bench (CPU shares)")
    router = router or f"tcp/127.0.0.1:{free_port()}"
    opts = UpOptions(
        robot_id="bench",
        router=router,
        monitor_port=free_port(),
        rate_hz=rate_hz,
        prerender_frames=prerender_frames,
        overrides=dict(overrides or {}),
    )
    report: dict[str, Any] = {
        "host": host_facts(),
        "definitions": DEFINITIONS,
        "overrides": dict(overrides or {}),
        "goals": {"p50_ms": 20.0, "p99_ms": 33.0, "dropped_at_30fps": 0, "sustained_fps": 60.0},
    }
    console.print(f"bench pipeline: router {router}, logs in ", end="")
    with Supervisor(opts) as sup:
        console.print(str(sup.log_dir))
        with ZenohTransport(BusSettings(mode="peer", connect=[router], listen=["tcp/127.0.0.1:0"])) as bus:
            sub = bus.subscribe(keys.costmap("bench"), capacity=16384)
            _wait_ready(sup, sub, 180.0)
            report["main"] = measure(sup, sub, rate_hz, duration_s, warmup_s, console)
            ramp: list[dict[str, Any]] = []
            for r in ramp_rates:
                sup.opts.rate_hz = r
                sup.spawn("source")
                _wait_ready(sup, sub, 120.0)
                step = measure(sup, sub, r, ramp_duration_s, min(warmup_s, 3.0), console)
                ramp.append(step)
                if not step["sustained"]:
                    break
            report["ramp"] = ramp
    sustained = [s["rate_hz"] for s in [report["main"], *report["ramp"]] if s["sustained"]]
    report["highest_sustained_rate_hz"] = max(sustained) if sustained else None
    report["highest_costmap_rate_hz"] = max(s["costmap_rate_hz"] for s in [report["main"], *report["ramp"]])
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    _print(report, console)
    console.print(f"wrote {out}")
    return report


def free_port() -> int:
    """A free TCP port on loopback (for the bench's router and monitor)."""
    import socket

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def _fmt(v: Any) -> str:
    return "–" if v is None else (f"{v:.1f}" if isinstance(v, float) else str(v))


def _print(report: dict[str, Any], console: Console) -> None:
    table = Table(title="pipeline: frames sent/got, costmaps/s, dropped, end-to-end ms, sustained")
    # short headers: the table must fit 80 columns when the output is not a terminal
    for col in ("Hz", "s", "sent", "got", "got/s", "drop", "gated%", "own%", "p50", "p99", "ok"):
        table.add_column(col, justify="right")
    for step in [report["main"], *report["ramp"]]:
        e = step["end_to_end_ms"]
        table.add_row(
            _fmt(step["rate_hz"]),
            _fmt(step["window_s"]),
            _fmt(step["frames_published"]),
            _fmt(step["costmaps_received"]),
            _fmt(step["costmap_rate_hz"]),
            _fmt(step["dropped"]),
            "–" if step.get("gated_share") is None else f"{100 * step['gated_share']:.1f}",
            "–" if step.get("own_map_share") is None else f"{100 * step['own_map_share']:.1f}",
            _fmt(e["p50"]),
            _fmt(e["p99"]),
            "yes" if step["sustained"] else "no",
        )
    console.print(table)
    cpu = Table(
        title=f"CPU share at {report['main']['rate_hz']:g} Hz (1.0 = one core; host has {report['host']['cpu_count']})"
    )
    cpu.add_column("process")
    cpu.add_column("share", justify="right")
    for name, share in report["main"]["cpu_share"].items():
        cpu.add_row(name, f"{share:.2f}")
    console.print(cpu)
    stages = Table(title="per-stage ms at the main rate (p50 / p99)")
    stages.add_column("stage")
    stages.add_column("p50", justify="right")
    stages.add_column("p99", justify="right")
    for name, s in report["main"]["stages_ms"].items():
        stages.add_row(name, _fmt(s["p50"]), _fmt(s["p99"]))
    console.print(stages)
    console.print(
        f"highest sustained rate: {_fmt(report['highest_sustained_rate_hz'])} Hz; most costmaps/s seen: "
        f"{_fmt(report['highest_costmap_rate_hz'])}; 1-min load average before/after the main run: "
        f"{report['main']['load_average_1min_before_after']} on {report['host']['cpu_count']} cores"
    )
    for k, v in report["definitions"].items():
        console.print(f"  [dim]{k}: {v}[/]")


def run_cameras_bench(
    out: Path,
    counts: list[int],
    rate_hz: float,
    duration_s: float,
    warmup_s: float,
    console: Console,
    overrides: dict[str, list[str]] | None = None,
    prerender_frames: int = 20,
) -> dict[str, Any]:
    """For each rig size in ``counts``: the pipeline with that many simulated cameras at ``rate_hz``
    each, measured quiet and then with one busy loop taking a core, in one start of the services."""
    import subprocess
    import sys

    from glareguard.bus import BusSettings
    from glareguard.bus.zenoh_transport import ZenohTransport
    from glareguard.extras import require
    from glareguard.launch.supervisor import Supervisor, UpOptions
    from glareguard.schemas import keys
    from glareguard.services.source.settings import STANDARD_RIG

    require("bench", what="the pipeline bench (CPU shares)")
    report: dict[str, Any] = {
        "host": host_facts(),
        "definitions": DEFINITIONS,
        "load": {
            "rate_hz_per_camera": rate_hz,
            "window_s": duration_s,
            "warmup_s": warmup_s,
            "busy": "quiet, then one `while True: pass` process (one core of the host)",
            "prerender_frames": prerender_frames,
        },
        "overrides": dict(overrides or {}),  # the --set values: which configuration was measured
        "goals": {"gated_of_frames": 0.99, "dropped": 0, "p99_ms": 50.0, "one_camera_cpu_total": 0.15},
        "runs": [],
    }
    for n in counts:
        router = f"tcp/127.0.0.1:{free_port()}"
        cams = tuple(c.id for c in STANDARD_RIG[:n])
        opts = UpOptions(
            robot_id="bench",
            router=router,
            monitor_port=free_port(),
            rate_hz=rate_hz,
            cameras=n,
            prerender_frames=prerender_frames,
            overrides=dict(overrides or {}),
        )
        console.print(f"bench pipeline --cameras: {n} camera(s) {', '.join(cams)}, router {router}")
        with (
            Supervisor(opts) as sup,
            ZenohTransport(BusSettings(mode="peer", connect=[router], listen=["tcp/127.0.0.1:0"])) as bus,
        ):
            sub = bus.subscribe(keys.costmap("bench"), capacity=16384)
            _wait_ready(sup, sub, 180.0)
            for busy in (0, 1):
                if busy:
                    sup.spawn("source")
                    _wait_ready(sup, sub, 120.0)
                loops = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(busy)]
                try:
                    step = measure(sup, sub, rate_hz, duration_s, warmup_s, console, cams)
                finally:
                    for p in loops:
                        p.kill()
                        p.wait()
                step["busy_loops"] = busy
                report["runs"].append(step)
                console.print(_camera_row(step))
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    console.print(f"wrote {out}")
    return report


def _camera_row(r: dict[str, Any]) -> str:
    cpu = r["cpu_share"]
    e2e = r["end_to_end_ms"]
    return (
        f"N={len(r['cameras'])} busy={r.get('busy_loops', 0)}: cpu total {r['cpu_total']} "
        f"(source {cpu.get('source')}, reliability {cpu.get('reliability')}, fusion {cpu.get('fusion')}, "
        f"monitor {cpu.get('monitor')}), e2e p50 {e2e['p50']} p99 {e2e['p99']} ms, "
        f"dropped {r['dropped']} of {r['frames_published']}, gated of frames {r['gated_of_frames']}"
    )
