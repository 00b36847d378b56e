"""``glareguard bench ros``: cost of the ROS 2 side: CDR encode/decode, rmw_zenoh loopback, Foxglove.

* ``encode``/``decode``: a 12 x 12 m costmap at 0.05 m (240 x 240 cells) as nav_msgs/OccupancyGrid with
  glareguard's API (``glareguard.ros.messages``: our dataclass -> rosbags message -> ``serialize_cdr``)
  and ``rosbags``' ``serialize_cdr``/``deserialize_cdr`` on a prebuilt message; calls interleaved,
  median of ``reps`` each; the bytes are compared, so the bench is also a check; ``codec_ratio`` is
  glareguard's time over rosbags' alone (the conversion's share). The hand-written codec that
  rosbags replaced was timed in the same way before it went: ``docs/bench/ros.json``;
* ``loopback``: RosBridge -> rmw_zenoh-rule subscriber over TCP on 127.0.0.1 (two sessions, one
  process); latency = arrival time - the attachment's source timestamp (one clock);
* ``late_joiner``: a new subscriber session's time to its first map from the publisher cache;
* ``foxglove``: ``FoxgloveView.log_costmap`` with a live server and no client, and into MCAP.
"""

from __future__ import annotations

import json
import socket
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from glareguard.bench.host import host_facts
from glareguard.ros import messages as m

CELLS = 240


def _median_ms(fn: Callable[[], object], reps: int) -> float:
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times)


def _interleaved_medians_ms(fns: dict[str, Callable[[], object]], reps: int) -> dict[str, float]:
    """Median per function, the calls interleaved (a, b, c, a, b, c, ...) so host load drift hits all alike."""
    times: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(reps):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[name].append((time.perf_counter() - t0) * 1e3)
    return {name: statistics.median(ts) for name, ts in times.items()}


def _grid() -> m.OccupancyGrid:
    rng = np.random.default_rng(0)
    costs = rng.choice(np.array([0, 0, 0, 0, 50, 253, 254, 255], np.uint8), size=(CELLS, CELLS))
    return m.occupancy_grid_from_costmap(costs, 0.05, (-6.0, -6.0), "map", 1_700_000_000_000_000_000)


def _codec_rows(reps: int) -> tuple[list[dict[str, Any]], dict[str, float]]:
    """Encode/decode of the grid: glareguard's API (our dataclasses on rosbags) and rosbags alone."""
    grid = _grid()
    ours = m.encode_occupancy_grid(grid)
    ts = m.typestore()
    t = ts.types
    stamp = t["builtin_interfaces/msg/Time"](sec=grid.header.stamp.sec, nanosec=grid.header.stamp.nanosec)
    msg = t["nav_msgs/msg/OccupancyGrid"](
        header=t["std_msgs/msg/Header"](stamp=stamp, frame_id="map"),
        info=t["nav_msgs/msg/MapMetaData"](
            map_load_time=stamp,
            resolution=grid.info.resolution,
            width=CELLS,
            height=CELLS,
            origin=t["geometry_msgs/msg/Pose"](
                position=t["geometry_msgs/msg/Point"](x=-6.0, y=-6.0, z=0.0),
                orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
            ),
        ),
        data=grid.data.reshape(-1),
    )
    name = "nav_msgs/msg/OccupancyGrid"
    same = {
        "glareguard": True,
        "rosbags": bytes(ts.serialize_cdr(msg, name, little_endian=True)) == ours,
    }
    enc = _interleaved_medians_ms(
        {
            "glareguard": lambda: m.encode_occupancy_grid(grid),
            "rosbags": lambda: bytes(ts.serialize_cdr(msg, name, little_endian=True)),
        },
        reps,
    )
    dec = _interleaved_medians_ms(
        {
            "glareguard": lambda: m.decode_occupancy_grid(ours),
            "rosbags": lambda: ts.deserialize_cdr(ours, name),
        },
        reps,
    )
    rows = [
        {"part": part, "impl": impl, "median_ms": medians[impl], "bytes": len(ours), "same_bytes": same[impl]}
        for part, medians in (("encode", enc), ("decode", dec))
        for impl in medians
    ]
    ratios = {  # what the dataclass <-> rosbags message conversion costs on top of rosbags' serialiser
        "encode_glareguard_over_rosbags": enc["glareguard"] / enc["rosbags"],
        "decode_glareguard_over_rosbags": dec["glareguard"] / dec["rosbags"],
    }
    return rows, ratios


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _loopback(n_maps: int, rate_hz: float) -> dict[str, Any]:
    from glareguard.ros.bridge import OCCUPANCY_GRID, RmwTopicChecker, RosBridge, open_session, zenoh_config
    from glareguard.ros.settings import RosSettings

    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    costs = np.zeros((CELLS, CELLS), np.uint8)
    with RosBridge(RosSettings(enabled=True, connect=[], listen=[endpoint])) as bridge:
        bridge.publish_costmap(costs, 0.05, (0.0, 0.0), 1)
        session = open_session(zenoh_config("peer", connect=[endpoint]))
        try:
            t0 = time.perf_counter()
            checker = RmwTopicChecker(
                session, 0, "/glareguard/costmap", OCCUPANCY_GRID, m.decode_occupancy_grid
            )
            first = checker.wait_for(1, 10.0)
            late_ms = (time.perf_counter() - t0) * 1e3 if first else float("nan")
            publish_ms = []
            period = 1.0 / rate_hz
            next_t = time.perf_counter()
            for i in range(n_maps):
                next_t += period
                t1 = time.perf_counter()
                bridge.publish_costmap(costs, 0.05, (0.0, 0.0), 2 + i)
                publish_ms.append((time.perf_counter() - t1) * 1e3)
                time.sleep(max(0.0, next_t - time.perf_counter()))  # pacing of the bench, not synchronisation
            got = checker.wait_for(n_maps + 1, 5.0)
            checker.close()
        finally:
            session.close()  # type: ignore[no-untyped-call]
    lat = [(r.received_ns - r.attachment.source_timestamp_ns) / 1e6 for r in got[1:]]
    return {
        "maps_sent": n_maps,
        "maps_received": len(got) - 1,
        "rate_hz": rate_hz,
        "payload_bytes": len(m.encode_occupancy_grid(got[0].message)) if got else 0,
        "latency_ms_p50": statistics.median(lat) if lat else None,
        "latency_ms_p95": float(np.percentile(lat, 95)) if lat else None,
        "publish_call_ms_p50": statistics.median(publish_ms),
        "late_joiner_first_map_ms": late_ms,
    }


def _foxglove(reps: int) -> dict[str, Any]:
    try:
        from glareguard.interop.foxglove_view import FoxgloveView
    except ImportError:
        return {"skipped": "foxglove-sdk not installed"}
    costs = _grid().data.astype(np.uint8)
    with tempfile.TemporaryDirectory() as tmp:
        with FoxgloveView(port=0) as live:
            ws = _median_ms(lambda: live.log_costmap(costs, 0.05, (0.0, 0.0), 1), reps)
        with FoxgloveView(serve=False, mcap_path=Path(tmp) / "b.mcap") as rec:
            mc = _median_ms(lambda: rec.log_costmap(costs, 0.05, (0.0, 0.0), 1), reps)
    return {"log_costmap_server_ms": ws, "log_costmap_mcap_ms": mc}


def run_ros_bench(out: Path, reps: int, n_maps: int, rate_hz: float, console: Console) -> dict[str, Any]:
    with console.status("CDR codecs..."):
        codec_rows, codec_ratios = _codec_rows(reps)
    with console.status(f"rmw_zenoh loopback: {n_maps} maps at {rate_hz:g} Hz..."):
        loop = _loopback(n_maps, rate_hz)
    with console.status("Foxglove..."):
        fox = _foxglove(reps)
    report = {
        "definition": (
            f"{CELLS}x{CELLS} OccupancyGrid; codec: median of {reps} calls; loopback latency: arrival "
            "time.time_ns() minus attachment source timestamp, two zenoh sessions over TCP 127.0.0.1"
        ),
        "machine": host_facts(),
        "codec": codec_rows,
        "codec_ratio": codec_ratios,
        "loopback": loop,
        "foxglove": fox,
    }
    table = Table(title="glareguard bench ros")
    for col in ("part", "impl / metric", "value"):
        table.add_column(col)
    for r in codec_rows:
        value = r.get("skipped") or f"{r['median_ms']:.3f} ms ({r['bytes']} B, same bytes: {r['same_bytes']})"
        table.add_row(r["part"], r["impl"], value)
    for k, v in codec_ratios.items():
        table.add_row("codec", k, f"{v:.2f}")
    for k, v in loop.items():
        table.add_row("loopback", k, f"{v:.3f}" if isinstance(v, float) else str(v))
    for k, v in fox.items():
        table.add_row("foxglove", k, f"{v:.3f}" if isinstance(v, float) else str(v))
    console.print(table)
    console.print(report["definition"])
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    console.print(f"wrote {out}")
    return report
