"""The costmap watcher over the in-memory transport: seq gaps, latency, bytes, tokens, heartbeats."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from glareguard.bus import MemoryHub, MemoryTransport
from glareguard.bus.service import ServiceBase
from glareguard.deploy.watch import RobotStats, Watcher, fleet_rows, read_stats, run_watch, write_atomic
from glareguard.schemas import codec, keys
from glareguard.schemas.messages import Costmap, Header, SlowdownTrigger


def costmap(rid: str, seq: int, stamp_ns: int) -> Costmap:
    return Costmap(
        header=Header(robot_id=rid, seq=seq, stamp_ns=stamp_ns),
        resolution_m=0.05,
        origin_xy_m=(0.0, 0.0),
        occupancy=np.zeros((2, 3), dtype=np.int8),
        costs=np.zeros((2, 3), dtype=np.uint8),
        method="drm_rgf",
        low_reliability_ratio=0.0,
        degraded=False,
    )


def test_robot_stats_by_hand() -> None:
    s = RobotStats("r1")
    # Arrivals at 10.0, 10.1, 10.5 s; captured 5, 10 and 20 ms before; 100 bytes each; seq 0, 1, 4.
    for seq, t_s, lag_ms in ((0, 10.0, 5.0), (1, 10.1, 10.0), (4, 10.5, 20.0)):
        recv_ns = int(t_s * 1e9)
        s.on_costmap(seq, recv_ns - int(lag_ms * 1e6), 100, recv_ns)
    out = s.summary(now_s=11.0)
    assert out["seq"]["missing"] == 2 and out["seq"]["gap_events"] == 1
    assert out["bytes_total"] == 300
    assert abs(out["bytes_per_s"] - 300 / 0.5) < 1e-6
    assert abs(out["age_s"] - 0.5) < 1e-6
    assert abs(out["max_interarrival_s"] - 0.4) < 1e-6
    assert abs(out["latency_ms"]["p50"] - 10.0) < 1e-6
    assert abs(out["latency_ms"]["max"] - 20.0) < 1e-6


def test_watcher_follows_two_robots_and_counts_bad_messages() -> None:
    hub = MemoryHub()
    with MemoryTransport(hub) as watch_bus, MemoryTransport(hub) as robots:
        watcher = Watcher(watch_bus, ["r1", "r2"])
        base = ServiceBase(robots, "r1", "fusion")
        base.state = "ok"
        base.heartbeat(force=True)
        pub1, pub2 = robots.publisher(keys.costmap("r1")), robots.publisher(keys.costmap("r2"))
        slow = robots.publisher(keys.slowdown("r1"))
        now = time.time_ns()
        for seq in (0, 1, 2, 5):
            pub1.put(codec.encode(costmap("r1", seq, now)))
        pub2.put(codec.encode(costmap("r2", 7, now)))
        pub2.put(b"forged")
        slow.put(
            codec.encode(
                SlowdownTrigger(
                    header=Header(robot_id="r1", seq=5, stamp_ns=now),
                    active=True,
                    reason="low_reliability",
                    ratio=0.5,
                    on_threshold=0.4,
                    off_threshold=0.2,
                )
            )
        )
        assert watcher.pump(0.0) == 6
        snap = watcher.snapshot()
        r1, r2 = snap["robots"]["r1"], snap["robots"]["r2"]
        assert r1["seq"]["received"] == 4 and r1["seq"]["missing"] == 2
        assert r1["alive"] == ["fusion"] and r1["states"] == {"fusion": "ok"}
        assert r1["slowdown"] == {"messages": 1, "active": True, "reason": "low_reliability"}
        assert r2["seq"]["received"] == 1 and r2["bad_messages"] == 1 and r2["alive"] == []


def test_run_watch_writes_stats_file_atomically(tmp_path: Path) -> None:
    out = tmp_path / "w.json"
    with MemoryTransport() as bus:
        snap = run_watch(bus, ["r1"], out, interval_s=0.01, duration_s=0.05)
    assert read_stats(out) == json.loads(json.dumps(snap))
    assert [p.name for p in tmp_path.iterdir()] == ["w.json"]  # no temp file left behind


def test_read_stats_of_missing_or_torn_file_is_none(tmp_path: Path) -> None:
    assert read_stats(tmp_path / "nope.json") is None
    (tmp_path / "torn.json").write_text('{"t": 1', encoding="utf-8")
    assert read_stats(tmp_path / "torn.json") is None
    write_atomic(tmp_path / "ok.json", {"a": 1})
    assert read_stats(tmp_path / "ok.json") == {"a": 1}


def test_fleet_rows_one_per_robot_sorted_with_problems() -> None:
    snap = {
        "robots": {
            "r2": {
                "alive": ["fusion", "source"],
                "states": {"fusion": "fallback", "source": "ok"},
                "age_s": 0.25,
                "seq": {"received": 10, "missing": 2},
                "latency_ms": {"p50": 3.0, "p99": 9.0},
                "slowdown": {"active": True},
            },
            "r1": {"alive": [], "states": {}, "age_s": None, "seq": {"received": 0, "missing": 0}},
        }
    }
    rows = fleet_rows(snap)
    assert [r["robot"] for r in rows] == ["r1", "r2"]
    assert rows[0]["alive"] == "-" and rows[0]["p50_ms"] is None and rows[0]["slowdown"] is None
    assert rows[1]["alive"] == "fusion,source" and rows[1]["not_ok"] == "fusion:fallback"
    assert rows[1]["missing"] == 2 and rows[1]["p99_ms"] == 9.0 and rows[1]["slowdown"] is True
