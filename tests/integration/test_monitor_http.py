"""The monitor through a real uvicorn server on a free port, fed over real Zenoh sessions."""

from __future__ import annotations

import threading
import time

import httpx
import numpy as np

from glareguard.bus import BusSettings
from glareguard.bus.service import ServiceBase
from glareguard.bus.zenoh_transport import ZenohTransport
from glareguard.schemas import codec, keys
from glareguard.schemas.messages import Costmap, Header
from glareguard.services.monitor.node import MonitorNode
from glareguard.services.monitor.settings import MonitorSettings
from tests.integration.conftest import free_port, wait_for
from tests.unit.services.test_monitor_metrics import value


def test_monitor_serves_health_over_http(router_endpoint: str) -> None:
    port = free_port()
    settings = MonitorSettings(
        robot_id="itest",
        port=port,
        bus=BusSettings(mode="peer", connect=[router_endpoint]),
        expected_services=["fusion"],
    )
    stop = threading.Event()
    router = BusSettings(mode="router", listen=[router_endpoint], connect=[])
    with (
        ZenohTransport(router),
        ZenohTransport(settings.bus) as mon_bus,
        ZenohTransport(settings.bus) as svc_bus,
    ):
        node = MonitorNode(settings, mon_bus)
        server = threading.Thread(target=node.serve, args=(stop,), daemon=True)
        server.start()
        try:
            fusion = ServiceBase(svc_bus, "itest", "fusion", heartbeat_period_s=0.2)
            fusion.state = "ok"
            pub = svc_bus.publisher(keys.costmap("itest"))
            base = f"http://127.0.0.1:{port}"

            def healthy() -> bool:
                fusion.heartbeat()
                cm = Costmap(
                    header=Header(robot_id="itest", seq=1, stamp_ns=time.time_ns()),
                    resolution_m=0.05,
                    origin_xy_m=(0.0, 0.0),
                    occupancy=np.zeros((3, 3), np.int8),
                    costs=np.zeros((3, 3), np.uint8),
                    method="drm_rgf",
                    low_reliability_ratio=0.0,
                    degraded=False,
                )
                pub.put(codec.encode(cm))
                try:
                    return httpx.get(f"{base}/health", timeout=1.0).status_code == 200
                except httpx.TransportError:
                    return False  # uvicorn not listening yet

            wait_for(healthy, 10.0, "monitor /health 200")
            assert httpx.get(f"{base}/costmap", timeout=1.0).json()["rows"] == 3
            metrics = httpx.get(f"{base}/metrics", timeout=1.0).text
            assert value(metrics, "glareguard_pipeline_healthy", robot="itest") == 1
            assert value(metrics, "glareguard_gated_share", robot="itest") == 1
            # the fusion service goes away: its token disappears and /health turns 503
            fusion.stopping()
            svc_bus.close()
            wait_for(
                lambda: httpx.get(f"{base}/health", timeout=1.0).status_code == 503,
                5.0,
                "/health 503 after exit",
            )
            assert httpx.get(f"{base}/health", timeout=1.0).json()["services"]["fusion"]["alive"] is False
        finally:
            stop.set()
            server.join(timeout=10.0)
        assert not server.is_alive()
        assert keys.alive("itest", "monitor")


def test_one_monitor_serves_two_robots_over_http(router_endpoint: str) -> None:
    """Two robot ids publish heartbeats and costmaps over real Zenoh; one monitor shows both, /health
    is 200 only while both are healthy, and names the one that goes away."""
    port = free_port()
    robots = ["fleet-a", "fleet-b"]
    settings = MonitorSettings(
        robot_ids=robots,
        port=port,
        bus=BusSettings(mode="peer", connect=[router_endpoint]),
        expected_services=["fusion"],
        heartbeat_stale_s=1.0,
        costmap_stale_s=1.0,
    )
    stop = threading.Event()
    router = BusSettings(mode="router", listen=[router_endpoint], connect=[])
    with (
        ZenohTransport(router),
        ZenohTransport(settings.bus) as mon_bus,
        ZenohTransport(settings.bus) as bus_a,
        ZenohTransport(settings.bus) as bus_b,
    ):
        node = MonitorNode(settings, mon_bus)
        server = threading.Thread(target=node.serve, args=(stop,), daemon=True)
        server.start()
        try:
            buses = {"fleet-a": bus_a, "fleet-b": bus_b}
            fusions = {r: ServiceBase(buses[r], r, "fusion", heartbeat_period_s=0.2) for r in robots}
            pubs = {r: buses[r].publisher(keys.costmap(r)) for r in robots}
            seqs = dict.fromkeys(robots, 0)
            rows = {"fleet-a": 3, "fleet-b": 5}
            base = f"http://127.0.0.1:{port}"

            def publish(rid: str) -> None:
                fusions[rid].state = "ok"
                fusions[rid].heartbeat()
                seqs[rid] += 1
                cm = Costmap(
                    header=Header(robot_id=rid, seq=seqs[rid], stamp_ns=time.time_ns()),
                    resolution_m=0.05,
                    origin_xy_m=(0.0, 0.0),
                    occupancy=np.zeros((rows[rid], 3), np.int8),
                    costs=np.zeros((rows[rid], 3), np.uint8),
                    method="drm_rgf",
                    low_reliability_ratio=0.0,
                    degraded=False,
                )
                pubs[rid].put(codec.encode(cm))

            def status(path: str, *live: str) -> int:
                for rid in live:
                    publish(rid)
                try:
                    return httpx.get(f"{base}{path}", timeout=1.0).status_code
                except httpx.TransportError:
                    return 0  # uvicorn not listening yet

            t0 = time.monotonic()
            # only fleet-a publishes: it is healthy, the fleet is not
            wait_for(lambda: status("/health?robot=fleet-a", "fleet-a") == 200, 10.0, "fleet-a healthy")
            first = httpx.get(f"{base}/health", timeout=1.0)
            assert first.status_code == 503 and first.json()["unhealthy_robots"] == ["fleet-b"]
            # both publish: the fleet turns healthy
            wait_for(lambda: status("/health", *robots) == 200, 10.0, "fleet /health 200")
            t_healthy = time.monotonic() - t0
            listed = httpx.get(f"{base}/robots", timeout=1.0).json()
            assert listed["default"] == "fleet-a" and set(listed["robots"]) == set(robots)
            assert all(e["healthy"] and not e["stale"] for e in listed["robots"].values())
            assert httpx.get(f"{base}/costmap", timeout=1.0).json()["rows"] == 3
            assert httpx.get(f"{base}/costmap?robot=fleet-b", timeout=1.0).json()["rows"] == 5
            assert httpx.get(f"{base}/costmap?robot=nope", timeout=1.0).status_code == 404
            metrics = httpx.get(f"{base}/metrics", timeout=1.0).text
            for rid in robots:
                assert value(metrics, "glareguard_pipeline_healthy", robot=rid) == 1
            # fleet-b goes silent (fusion exits): the fleet is degraded and names fleet-b only
            fusions["fleet-b"].stopping()
            bus_b.close()
            t1 = time.monotonic()

            def b_down() -> bool:
                if status("/health", "fleet-a") != 503:
                    return False
                body = httpx.get(f"{base}/health", timeout=1.0).json()
                return bool(body["unhealthy_robots"] == ["fleet-b"])

            wait_for(b_down, 5.0, "fleet-b unhealthy, fleet-a not")
            t_down = time.monotonic() - t1
            b = httpx.get(f"{base}/robots", timeout=1.0).json()["robots"]["fleet-b"]
            assert b["healthy"] is False and b["unhealthy_services"] == ["fusion"]
            assert status("/health?robot=fleet-a", "fleet-a") == 200
            print(
                f"\nfleet monitor: healthy {t_healthy:.2f} s after start, fleet-b degraded {t_down:.2f} s after exit"
            )
        finally:
            stop.set()
            server.join(timeout=10.0)
        assert not server.is_alive()
