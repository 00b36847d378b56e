"""The monitor through a real uvicorn server on a free port, fed over real Zenoh sessions."""

from __future__ import annotations

import threading
import time

import httpx
import numpy as np

from glareguard.bus import BusSettings
from glareguard.bus.service import ServiceBase
from glareguard.bus.zenoh_transport import ZenohTransport
from schemas import codec, keys
from schemas.messages import Costmap, Header
from services.monitor.node import MonitorNode
from services.monitor.settings import MonitorSettings
from tests.integration.conftest import free_port, wait_for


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
            assert (
                'glareguard_pipeline_healthy{robot="itest"} 1'
                in httpx.get(f"{base}/metrics", timeout=1.0).text
            )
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
