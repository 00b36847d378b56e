"""Monitor state and HTTP API, fed over the in-memory transport, queried through httpx's ASGI transport."""

from __future__ import annotations

import asyncio
import time
from typing import Any

import httpx
import numpy as np
import pytest

from glareguard.bus import MemoryHub, MemoryTransport
from glareguard.bus.service import ServiceBase
from glareguard.schemas import codec, keys
from glareguard.schemas.messages import Costmap, Header, ReliabilityMap, RgbdFrame, SlowdownTrigger
from glareguard.services.monitor.app import create_app
from glareguard.services.monitor.latency import LatencyWindow
from glareguard.services.monitor.node import MonitorNode
from glareguard.services.monitor.settings import MonitorSettings
from tests.unit.services.fakes import K

RID = "r1"


def get(app: Any, path: str) -> httpx.Response:
    async def go() -> httpx.Response:
        async with httpx.AsyncClient(transport=httpx.ASGITransport(app=app), base_url="http://t") as client:
            return await client.get(path)

    return asyncio.run(go())


def costmap(seq: int, stamp_ns: int, fallback: bool = False) -> Costmap:
    costs = np.array([[0, 254], [255, 100]], dtype=np.uint8)
    occ = np.array([[0, 100], [-1, 0]], dtype=np.int8)
    return Costmap(
        header=Header(robot_id=RID, seq=seq, stamp_ns=stamp_ns, timings_ms={"fusion.update": 3.0}),
        resolution_m=0.05,
        origin_xy_m=(-6.0, -6.0),
        occupancy=occ,
        costs=costs,
        method="validity_gating" if fallback else "drm_rgf",
        fallback=fallback,
        low_reliability_ratio=0.1,
        degraded=False,
    )


@pytest.fixture
def rig() -> Any:
    hub = MemoryHub()
    settings = MonitorSettings(robot_id=RID, heartbeat_stale_s=1.0)
    with MemoryTransport(hub) as mon_bus, MemoryTransport(hub) as svc_bus:
        node = MonitorNode(settings, mon_bus)
        services = {
            n: ServiceBase(svc_bus, RID, n, heartbeat_period_s=0.2) for n in settings.expected_services
        }
        yield node, services, svc_bus


def test_latency_window_percentiles_by_hand() -> None:
    w = LatencyWindow(window_s=10.0)
    for i, ms in enumerate([1.0, 2.0, 3.0, 4.0, 100.0]):
        w.add("e2e", ms, now=float(i))
    s = w.summary(now=5.0)["e2e"]
    assert s["count"] == 5 and s["p50"] == 3.0 and s["max"] == 100.0
    # numpy linear interpolation: p95 between 4 and 100 at fraction 0.8 -> 4 + 0.8 * 96
    assert s["p95"] == pytest.approx(80.8)
    assert w.summary(now=13.5)["e2e"]["count"] == 1  # samples older than 10 s fall out
    assert w.summary(now=100.0) == {}


def test_health_goes_ok_then_degraded_on_fallback_and_on_missing_service(rig: Any) -> None:
    node, services, svc_bus = rig
    app = create_app(node.state)
    node.pump(0.0)
    r = get(app, "/health")
    # tokens are declared when a service starts; heartbeats have not been sent yet
    assert r.status_code == 503
    assert r.json()["services"]["fusion"]["problems"] == ["no heartbeat yet"]
    assert r.json()["problems"][0] == "no costmap received yet"
    assert "fusion: no heartbeat yet" in r.json()["problems"]
    assert r.json()["reasons"] == ["no_costmap", "service_missing"]
    for svc in services.values():
        svc.state = "ok"
        svc.heartbeat(force=True)
    pub = svc_bus.publisher(keys.costmap(RID))
    pub.put(codec.encode(costmap(1, time.time_ns() - 5_000_000)))
    node.pump(0.0)
    r = get(app, "/health")
    assert r.status_code == 200, r.json()
    body = r.json()
    assert body["status"] == "ok" and all(e["alive"] and e["healthy"] for e in body["services"].values())
    # fusion reports fallback: both its state and the costmap flag make the pipeline degraded
    services["fusion"].state = "fallback"
    services["fusion"].detail = "reliability maps stale"
    services["fusion"].heartbeat(force=True)
    pub.put(codec.encode(costmap(2, time.time_ns(), fallback=True)))
    node.pump(0.0)
    r = get(app, "/health")
    assert r.status_code == 503
    assert r.json()["fallback"] is True
    assert r.json()["services"]["fusion"]["problems"] == ["state fallback: reliability maps stale"]


def test_latency_costmap_png_slowdown_metrics_and_sse(rig: Any) -> None:
    node, _, svc_bus = rig
    app = create_app(node.state)
    assert get(app, "/costmap").status_code == 404
    assert get(app, "/costmap.png").status_code == 404
    pub = svc_bus.publisher(keys.costmap(RID))
    pub.put(codec.encode(costmap(7, time.time_ns() - 12_000_000)))
    slow = svc_bus.publisher(keys.slowdown(RID))
    for active in (False, True, True, False):
        trig = SlowdownTrigger(
            header=Header(robot_id=RID, seq=7, stamp_ns=1),
            active=active,
            reason="low_reliability" if active else "clear",
            ratio=0.5 if active else 0.1,
            on_threshold=0.4,
            off_threshold=0.25,
        )
        slow.put(codec.encode(trig))
    rel = ReliabilityMap.quantise(
        Header(robot_id=RID, seq=7, stamp_ns=1), np.full((8, 8), 0.2, np.float32), "m1", 0.3
    )
    maps = svc_bus.publisher(keys.reliability(RID))
    node.pump(0.0)  # a preview is due: the monitor subscribes to the maps now and takes the next one
    maps.put(codec.encode(rel))
    svc_bus.publisher(keys.costmap(RID)).put(b"\x00garbage")
    node.pump(0.0)
    lat = get(app, "/latency").json()["stages"]
    assert lat["end_to_end"]["count"] == 1 and lat["end_to_end"]["p50"] >= 12.0
    assert lat["fusion.update"]["p99"] == 3.0
    meta = get(app, "/costmap").json()
    assert (
        meta["seq"] == 7
        and meta["rows"] == 2
        and meta["cells"] == {"unknown": 1, "lethal": 1, "inscribed": 0, "free": 1}
    )
    png = get(app, "/costmap.png?scale=1")
    assert png.headers["content-type"] == "image/png" and png.content[:8] == b"\x89PNG\r\n\x1a\n"
    plain = get(app, "/reliability.png")
    assert plain.status_code == 200
    node.state.on_rgb(np.full((8, 8, 3), 200, np.uint8))  # same stride as the 8x8 map preview: 2x2
    overlay = get(app, "/reliability.png")
    assert overlay.status_code == 200 and overlay.content != plain.content
    assert get(app, "/reliability").json()["low_ratio"] == 1.0
    sd = get(app, "/slowdown").json()
    assert sd["active"] is False and [t["active"] for t in sd["transitions"]] == [False, True, False]
    from tests.unit.services.test_monitor_metrics import value

    text = get(app, "/metrics").text
    assert value(text, "glareguard_monitor_messages_total", robot="r1", kind="bad_messages") == 1
    assert value(
        text, "glareguard_latency_seconds", robot="r1", stage="fusion.update", percentile="99"
    ) == pytest.approx(0.003)
    assert value(text, "glareguard_slowdown_active", robot="r1") == 0
    events = get(app, "/events?limit=2")
    assert events.headers["content-type"].startswith("text/event-stream")
    assert events.text.count("event: status\n") == 2 and '"costmap_seq": 7' in events.text
    assert get(app, "/openapi.json").json()["info"]["title"] == "glareguard monitor"
    assert "EventSource" in get(app, "/").text


def test_stale_heartbeat_is_unhealthy(rig: Any) -> None:
    node, services, _ = rig
    for svc in services.values():
        svc.state = "ok"
        svc.heartbeat(force=True)
    node.pump(0.0)
    later = time.monotonic() + 5.0
    health = node.state.health(now=later)
    assert health["status"] == "degraded"
    assert all(any("heartbeat stale" in p for p in e["problems"]) for e in health["services"].values())


def test_event_stream_ends_when_the_server_stops(rig: Any) -> None:
    node, _, _ = rig
    calls = iter([False, False, True])
    app = create_app(node.state, stopping=lambda: next(calls))
    events = get(app, "/events")  # no limit: only the stop ends it
    assert events.text.count("event: status\n") == 2


def test_previews_subscribe_only_while_one_is_due() -> None:
    """Reliability maps and frames feed a preview: the monitor takes one of each per preview interval
    and is not subscribed in between, so the maps published meanwhile never reach it."""
    hub = MemoryHub()
    settings = MonitorSettings(robot_id=RID, preview_interval_s=60.0, rgb_overlay=True)
    with MemoryTransport(hub) as mon_bus, MemoryTransport(hub) as svc_bus:
        node = MonitorNode(settings, mon_bus)
        maps = svc_bus.publisher(keys.reliability(RID))
        frames = svc_bus.publisher(keys.rgbd(RID))
        rel = ReliabilityMap.quantise(
            Header(robot_id=RID, seq=3, stamp_ns=1), np.full((8, 8), 0.2, np.float32), "m1", 0.3
        )
        node.pump(0.0)  # due at start: both preview subscriptions open
        feed = node._feeds[0]
        assert feed.reliability is not None and feed.frames is not None
        frame = RgbdFrame.from_metres(
            Header(robot_id=RID, seq=3, stamp_ns=1),
            K,
            np.ones((K.height, K.width), np.float32),
            np.eye(4),
            np.full((K.height, K.width, 3), 90, np.uint8),
        )
        maps.put(codec.encode(rel))
        frames.put(codec.encode(frame))
        node.pump(0.0)
        assert node.state.counters["reliability_received"] == 1
        assert feed.reliability is None and feed.frames is None  # both taken: unsubscribed
        _, meta = node.state.reliability_preview()
        assert meta["seq"] == 3 and node.state.rgb_preview() is not None
        for _ in range(5):
            maps.put(codec.encode(rel))
        node.pump(0.0)
        assert node.state.counters["reliability_received"] == 1  # not due for 60 s: none received
        sizes = []
        for _ in range(3):  # more preview cycles: closed subscriptions are let go, not accumulated
            feed.next_preview = 0.0
            node.pump(0.0)
            maps.put(codec.encode(rel))
            frames.put(codec.encode(frame))
            node.pump(0.0)
            sizes.append(len(mon_bus._handles))
        assert node.state.counters["reliability_received"] == 4
        assert sizes[0] == sizes[1] == sizes[2]
