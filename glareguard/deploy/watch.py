"""``glareguard deploy watch``: a costmap subscriber for any host, and the probe of the multi-host
test, the fleet bench and the soak.

It joins the bus with a zenoh client config, subscribes to ``glareguard/<robot>/costmap`` of each
robot, and keeps per robot: a ``SeqTracker`` (gaps counted, never hidden), end-to-end latency
(capture stamp -> arrival; both hosts read one clock here, so it is exact on one machine and needs
synchronised clocks across machines), bytes per second, the services whose liveliness tokens are alive
and the latest heartbeat state of each. Optionally it polls a monitor's ``/health`` (HTTP stays on the
monitor's loopback, and the watcher runs on the same host). Every ``interval_s`` it writes all of it
as JSON to ``--out`` (atomically: write to a temp file, then rename), so another process can follow.
"""

from __future__ import annotations

import json
import os
import threading
import time
import urllib.error
import urllib.request
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from glareguard.bus.ring import Sample
from glareguard.bus.transport import Transport
from glareguard.deploy.seqgaps import SeqTracker
from glareguard.schemas.encoding import Encoding, costmap_key, payload_of


@dataclass
class RobotStats:
    """What the watcher knows about one robot."""

    robot_id: str
    seq: SeqTracker = field(default_factory=SeqTracker)
    bytes_total: int = 0
    last_arrival_s: float | None = None  # time.time() of the newest costmap
    bad: int = 0
    latencies_ms: deque[float] = field(default_factory=lambda: deque(maxlen=20000))
    alive: set[str] = field(default_factory=set)
    states: dict[str, str] = field(default_factory=dict)
    first_arrival_s: float | None = None
    max_interarrival_s: float = 0.0  # longest wait between two costmaps (a stall shows here)
    slowdown_msgs: int = 0
    slowdown_active: bool | None = None
    slowdown_reason: str | None = None

    def on_costmap(self, seq: int, stamp_ns: int, size: int, received_ns: int) -> None:
        self.seq.push(seq)
        self.bytes_total += size
        now_s = received_ns / 1e9
        self.first_arrival_s = self.first_arrival_s if self.first_arrival_s is not None else now_s
        if self.last_arrival_s is not None:
            self.max_interarrival_s = max(self.max_interarrival_s, now_s - self.last_arrival_s)
        self.last_arrival_s = now_s
        self.latencies_ms.append(max(0.0, (received_ns - stamp_ns) / 1e6))

    def summary(self, now_s: float) -> dict[str, Any]:
        lat = np.asarray(self.latencies_ms, dtype=np.float64)
        span = (
            (self.last_arrival_s - self.first_arrival_s)
            if self.last_arrival_s is not None and self.first_arrival_s is not None
            else 0.0
        )
        return {
            "seq": self.seq.as_dict(),
            "bytes_total": self.bytes_total,
            "bytes_per_s": self.bytes_total / span if span > 0 else None,
            "age_s": None if self.last_arrival_s is None else now_s - self.last_arrival_s,
            "max_interarrival_s": self.max_interarrival_s,
            "slowdown": {
                "messages": self.slowdown_msgs,
                "active": self.slowdown_active,
                "reason": self.slowdown_reason,
            },
            "bad_messages": self.bad,
            "latency_ms": {
                "n": int(lat.size),
                "p50": float(np.percentile(lat, 50)) if lat.size else None,
                "p99": float(np.percentile(lat, 99)) if lat.size else None,
                "max": float(lat.max()) if lat.size else None,
            },
            "alive": sorted(self.alive),
            "states": dict(self.states),
        }


def write_atomic(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=1), encoding="utf-8")
    os.replace(tmp, path)


def read_stats(path: Path) -> dict[str, Any] | None:
    """The watcher's latest stats, or None while it has written none."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None
    return data if isinstance(data, dict) else None


def fetch_health(url: str, timeout_s: float = 1.0) -> dict[str, Any]:
    """GET a monitor's /health: its JSON body plus the HTTP status (503 = degraded), or the error."""
    try:
        with urllib.request.urlopen(url, timeout=timeout_s) as resp:
            body = json.loads(resp.read())
            return {"http_status": resp.status, **body}
    except urllib.error.HTTPError as exc:
        try:
            body = json.loads(exc.read())
        except (json.JSONDecodeError, OSError):
            body = {}
        return {"http_status": exc.code, **body}
    except (urllib.error.URLError, OSError, json.JSONDecodeError) as exc:
        return {"http_status": None, "error": str(exc)}


class Watcher:
    """Subscribes to the costmaps, heartbeats and liveliness of ``robot_ids`` on ``transport``."""

    def __init__(self, transport: Transport, robot_ids: list[str], encoding: Encoding = "full") -> None:
        from glareguard.schemas import keys

        self.robots = {r: RobotStats(r) for r in robot_ids}
        self.encoding: Encoding = encoding
        self._subs = {r: transport.subscribe(costmap_key(r, encoding), capacity=4096) for r in robot_ids}
        self._status = {r: transport.subscribe(keys.status(r), capacity=256) for r in robot_ids}
        self._alive = {r: transport.liveliness(keys.alive(r)) for r in robot_ids}
        self._slowdown = {r: transport.subscribe(keys.slowdown(r), capacity=256) for r in robot_ids}
        self.health: dict[str, Any] | None = None
        self.started_s = time.time()

    def _costmap(self, stats: RobotStats, sample: Sample) -> None:
        from glareguard.errors import SchemaError
        from glareguard.schemas import codec
        from glareguard.schemas.messages import Costmap

        try:
            cm = codec.decode(payload_of(sample.payload, self.encoding), Costmap)
        except SchemaError:
            stats.bad += 1
            return
        stats.on_costmap(cm.header.seq, cm.header.stamp_ns, len(sample.payload), sample.received_ns)

    def pump(self, timeout_s: float = 0.05) -> int:
        from glareguard.errors import SchemaError
        from glareguard.schemas import codec, keys
        from glareguard.schemas.messages import Heartbeat, SlowdownTrigger

        handled = 0
        deadline = time.monotonic() + timeout_s
        for rid, sub in self._subs.items():
            stats = self.robots[rid]
            first = sub.recv(max(0.0, deadline - time.monotonic()))
            for sample in ([first] if first else []) + sub.drain():
                self._costmap(stats, sample)
                handled += 1
            for sample in self._status[rid].drain():
                try:
                    hb = codec.decode(sample.payload, Heartbeat)
                except SchemaError:
                    stats.bad += 1
                    continue
                stats.states[hb.service] = hb.state
            for sample in self._slowdown[rid].drain():
                try:
                    trig = codec.decode(sample.payload, SlowdownTrigger)
                except SchemaError:
                    stats.bad += 1
                    continue
                stats.slowdown_msgs += 1
                stats.slowdown_active, stats.slowdown_reason = trig.active, trig.reason
            stats.alive = {keys.service_of(k) for k in self._alive[rid].alive()}
        return handled

    def snapshot(self) -> dict[str, Any]:
        now = time.time()
        return {
            "t": now,
            "pid": os.getpid(),
            "encoding": self.encoding,
            "uptime_s": now - self.started_s,
            "robots": {r: s.summary(now) for r, s in self.robots.items()},
            "health": self.health,
        }


def run_watch(
    transport: Transport,
    robot_ids: list[str],
    out: Path,
    interval_s: float = 0.25,
    health_url: str | None = None,
    stop: threading.Event | None = None,
    duration_s: float | None = None,
    encoding: Encoding = "full",
    on_snapshot: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Pump until ``stop`` (or ``duration_s``), writing the snapshot to ``out`` every ``interval_s``
    (and handing it to ``on_snapshot``, e.g. a live table)."""
    stop = stop or threading.Event()
    watcher = Watcher(transport, robot_ids, encoding)
    end = None if duration_s is None else time.monotonic() + duration_s
    next_write = 0.0
    while not stop.is_set() and (end is None or time.monotonic() < end):
        watcher.pump(0.05)
        now = time.monotonic()
        if now >= next_write:
            next_write = now + interval_s
            if health_url:
                watcher.health = fetch_health(health_url)
            snap = watcher.snapshot()
            write_atomic(out, snap)
            if on_snapshot is not None:
                on_snapshot(snap)
    snap = watcher.snapshot()
    write_atomic(out, snap)
    return snap


def fleet_rows(snapshot: dict[str, Any]) -> list[dict[str, Any]]:
    """One row per robot for a fleet table: services alive, their states, costmap age and rate, gaps."""
    rows = []
    for rid, r in sorted(snapshot.get("robots", {}).items()):
        lat = r.get("latency_ms") or {}
        states = r.get("states") or {}
        rows.append(
            {
                "robot": rid,
                "alive": ",".join(r.get("alive") or []) or "-",
                "not_ok": ",".join(f"{n}:{st}" for n, st in sorted(states.items()) if st != "ok") or "-",
                "costmap_age_s": r.get("age_s"),
                "received": r["seq"]["received"],
                "missing": r["seq"]["missing"],
                "p50_ms": lat.get("p50"),
                "p99_ms": lat.get("p99"),
                "slowdown": (r.get("slowdown") or {}).get("active"),
            }
        )
    return rows
