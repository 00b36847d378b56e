"""One monitor watching several robots: settings, per-robot routing, fleet /health, /robots, ?robot=,
/metrics labels. In-memory transport, HTTP through httpx's ASGI transport."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pytest
from pydantic import ValidationError

from glareguard.bus import MemoryHub, MemoryTransport
from glareguard.bus.service import ServiceBase
from glareguard.schemas import codec, keys
from glareguard.schemas.messages import Costmap, Header, SlowdownTrigger
from glareguard.services.monitor.app import create_app
from glareguard.services.monitor.node import MonitorNode
from glareguard.services.monitor.settings import MonitorSettings
from glareguard.services.monitor.state import FleetState, MonitorState
from tests.unit.services.test_monitor import get
from tests.unit.services.test_monitor_metrics import value

ROBOTS = ["alpha", "beta"]


def costmap(rid: str, seq: int, rows: int, fallback: bool = False) -> Costmap:
    return Costmap(
        header=Header(robot_id=rid, seq=seq, stamp_ns=time.time_ns() - 4_000_000),
        resolution_m=0.05,
        origin_xy_m=(0.0, 0.0),
        occupancy=np.zeros((rows, 2), np.int8),
        costs=np.zeros((rows, 2), np.uint8),
        method="validity_gating" if fallback else "drm_rgf",
        fallback=fallback,
        low_reliability_ratio=0.0,
        degraded=False,
    )


@pytest.fixture
def fleet_rig() -> Any:
    hub = MemoryHub()
    settings = MonitorSettings(
        robot_ids=ROBOTS,
        expected_services=["fusion"],
        heartbeat_stale_s=1.0,
        costmap_stale_s=3.0,  # a loaded host must not turn the steps below stale
        gate_window_s=3.0,
    )
    with MemoryTransport(hub) as mon_bus, MemoryTransport(hub) as svc_bus:
        node = MonitorNode(settings, mon_bus)
        fusions = {r: ServiceBase(svc_bus, r, "fusion", heartbeat_period_s=0.2) for r in ROBOTS}
        for f in fusions.values():
            f.state = "ok"
        yield node, fusions, svc_bus, hub


def test_settings_robot_list_defaults_to_robot_id_and_wins_over_it() -> None:
    assert MonitorSettings(robot_id="solo").robot_ids == ["solo"]
    assert MonitorSettings().robot_ids == ["robot"]
    s = MonitorSettings(robot_id="ignored", robot_ids=["r2", "r1"])
    assert s.robot_id == "r2" and s.robot_ids == ["r2", "r1"]  # the first is the default
    for bad in (["r1", "r1"], ["has space"], ["a/b"], ["*"]):
        with pytest.raises(ValidationError):
            MonitorSettings(robot_ids=bad)


def test_numeric_robot_ids_from_overrides_are_names() -> None:
    from glareguard.settings import apply_overrides

    data = apply_overrides(MonitorSettings().model_dump(), ["robot_ids=[7,robot8]", "robot_id=7"])
    s = MonitorSettings.model_validate(data)
    assert s.robot_ids == ["7", "robot8"] and s.robot_id == "7"
    with pytest.raises(ValidationError):
        MonitorSettings(robot_ids=[True])  # type: ignore[list-item]


def test_single_state_is_a_one_robot_fleet() -> None:
    state = MonitorState(MonitorSettings(robot_id="solo"))
    fleet = FleetState.of(state)
    assert fleet.default is state and fleet.get(None) is state and fleet.get("solo") is state
    assert fleet.get("other") is None and list(fleet.robots) == ["solo"]


def test_each_robot_has_its_own_state_and_fleet_health_needs_all(fleet_rig: Any) -> None:
    node, fusions, svc_bus, hub = fleet_rig
    app = create_app(node.fleet)
    # the monitor announces itself under every watched robot
    assert hub.tokens == {keys.alive(r, "monitor"): 1 for r in ROBOTS} | {
        keys.alive(r, "fusion"): 1 for r in ROBOTS
    }
    fusions["alpha"].heartbeat(force=True)
    svc_bus.publisher(keys.costmap("alpha")).put(codec.encode(costmap("alpha", 3, rows=4)))
    node.pump(0.0)
    r = get(app, "/health")
    assert r.status_code == 503
    body = r.json()
    # the top level still describes the default (first) robot, but the status is the fleet's
    assert body["robot_id"] == "alpha" and body["services"]["fusion"]["healthy"] is True
    assert body["unhealthy_robots"] == ["beta"]
    # ... and the problems name beta's, so the 503 says why
    assert body["problems"] == ["beta: no costmap received yet", "beta: fusion: no heartbeat yet"]
    assert body["reasons"] == ["no_costmap", "service_missing"]
    assert get(app, "/health?robot=alpha").json()["problems"] == []
    assert body["robots"]["alpha"]["healthy"] is True and body["robots"]["beta"]["healthy"] is False
    assert body["robots"]["beta"]["stale"] is True and body["robots"]["beta"]["costmap_age_s"] is None
    assert get(app, "/health?robot=alpha").status_code == 200
    beta = get(app, "/health?robot=beta")
    assert beta.status_code == 503 and beta.json()["robot_id"] == "beta"
    assert beta.json()["services"]["fusion"]["problems"] == ["no heartbeat yet"]
    assert get(app, "/costmap?robot=beta").status_code == 404
    # beta speaks up: a costmap of another size, so the two maps cannot be confused
    fusions["beta"].heartbeat(force=True)
    svc_bus.publisher(keys.costmap("beta")).put(codec.encode(costmap("beta", 9, rows=6)))
    node.pump(0.0)
    r = get(app, "/health")
    assert r.status_code == 200, r.json()
    assert r.json()["unhealthy_robots"] == []
    assert get(app, "/costmap").json()["rows"] == 4  # default robot
    cm_beta = get(app, "/costmap?robot=beta").json()
    assert cm_beta["rows"] == 6 and cm_beta["seq"] == 9 and cm_beta["robot_id"] == "beta"
    assert get(app, "/costmap.png?robot=beta&scale=1").content[:4] == b"\x89PNG"
    lat = get(app, "/latency?robot=beta").json()
    assert lat["robot_id"] == "beta" and lat["stages"]["end_to_end"]["count"] == 1
    assert get(app, "/latency?robot=alpha").json()["stages"]["end_to_end"]["count"] == 1
    # beta falls back: only beta turns unhealthy, with fallback in its summary
    fusions["beta"].state = "fallback"
    fusions["beta"].heartbeat(force=True)
    svc_bus.publisher(keys.costmap("beta")).put(codec.encode(costmap("beta", 10, rows=6, fallback=True)))
    node.pump(0.0)
    robots = get(app, "/robots").json()
    assert robots["default"] == "alpha" and list(robots["robots"]) == ROBOTS
    assert robots["robots"]["beta"]["fallback"] is True and robots["robots"]["beta"]["healthy"] is False
    assert robots["robots"]["beta"]["stale"] is False
    assert robots["robots"]["beta"]["unhealthy_services"] == ["fusion"]
    assert robots["robots"]["alpha"] == {
        "healthy": True,
        "stale": False,
        "stale_services": [],
        "fallback": False,
        "costmap_age_s": robots["robots"]["alpha"]["costmap_age_s"],
        "unhealthy_services": [],
        "reasons": [],
        "problems": [],
        "method": "drm_rgf",
        "gated_share": 1.0,
        "costmaps_in_window": 1,
    }
    assert 0.0 <= robots["robots"]["alpha"]["costmap_age_s"] < 2.0
    assert get(app, "/health").json()["unhealthy_robots"] == ["beta"]


def test_stale_robot_is_reported_stale_with_its_services(fleet_rig: Any) -> None:
    node, fusions, svc_bus, _ = fleet_rig
    for r in ROBOTS:
        fusions[r].heartbeat(force=True)
        svc_bus.publisher(keys.costmap(r)).put(codec.encode(costmap(r, 1, rows=2)))
    node.pump(0.0)
    later = time.monotonic() + 5.0  # past heartbeat_stale_s and costmap_stale_s
    summary = node.fleet.summary(now=later)
    assert all(e["stale"] and e["stale_services"] == ["fusion"] for e in summary.values())
    assert node.fleet.health(now=later)["unhealthy_robots"] == ROBOTS


def test_message_naming_another_robot_is_bad_and_routed_nowhere(fleet_rig: Any) -> None:
    node, _, svc_bus, _ = fleet_rig
    # a costmap whose header says beta, published on alpha's key: counted bad for alpha, dropped
    svc_bus.publisher(keys.costmap("alpha")).put(codec.encode(costmap("beta", 1, rows=2)))
    svc_bus.publisher(keys.costmap("beta")).put(b"\x01garbage")
    node.pump(0.0)
    alpha, beta = node.fleet.robots["alpha"], node.fleet.robots["beta"]
    assert alpha.costmap() is None and beta.costmap() is None
    assert alpha.counters["bad_messages"] == 1 and beta.counters["bad_messages"] == 1
    assert alpha.counters["costmaps_received"] == 0


def test_unknown_robot_is_404_on_every_endpoint(fleet_rig: Any) -> None:
    node, _, _, _ = fleet_rig
    app = create_app(node.fleet)
    for path in (
        "/health",
        "/latency",
        "/slowdown",
        "/costmap",
        "/costmap.png",
        "/reliability",
        "/reliability.png",
        "/events?limit=1&",
        "/",
    ):
        sep = "" if path.endswith("&") else ("&" if "?" in path else "?")
        r = get(app, f"{path}{sep}robot=gamma")
        assert r.status_code == 404, path
        assert r.json()["robots"] == ROBOTS, path


def test_slowdown_events_and_metrics_by_robot(fleet_rig: Any) -> None:
    node, _, svc_bus, _ = fleet_rig
    app = create_app(node.fleet)
    trig = SlowdownTrigger(
        header=Header(robot_id="beta", seq=4, stamp_ns=1),
        active=True,
        reason="low_reliability",
        ratio=0.6,
        on_threshold=0.4,
        off_threshold=0.25,
    )
    svc_bus.publisher(keys.slowdown("beta")).put(codec.encode(trig))
    svc_bus.publisher(keys.costmap("alpha")).put(codec.encode(costmap("alpha", 2, rows=2)))
    node.pump(0.0)
    alpha = get(app, "/slowdown").json()
    assert alpha == {
        "robot_id": "alpha",
        "known": False,
        "active": None,
        "transitions": [],
        # no trigger from alpha's fusion, but alpha is not healthy (no heartbeat): slow down anyway
        "effective_active": True,
        "effective_reasons": ["service_missing"],
        "health_status": "degraded",
    }
    sd = get(app, "/slowdown?robot=beta").json()
    assert sd["active"] is True and sd["ratio"] == 0.6 and len(sd["transitions"]) == 1
    events = get(app, "/events?limit=1&robot=beta").text
    assert '"robot_id": "beta"' in events and '"slowdown_active": true' in events
    text = get(app, "/metrics").text
    assert value(text, "glareguard_slowdown_active", robot="beta") == 1
    assert value(text, "glareguard_slowdown_active", robot="alpha") is None  # alpha never sent a trigger
    assert value(text, "glareguard_slowdown_effective_active", robot="alpha") == 1  # ... but is unhealthy
    assert value(text, "glareguard_pipeline_healthy", robot="alpha") == 0  # no heartbeat from its fusion
    assert value(text, "glareguard_monitor_messages_total", robot="alpha", kind="costmaps_received") == 1
    assert value(text, "glareguard_monitor_messages_total", robot="beta", kind="costmaps_received") == 0
    assert value(text, "glareguard_fleet_healthy") == 0
    # every family is declared once, even with two robots' samples
    assert text.count("# TYPE glareguard_pipeline_healthy gauge") == 1
    assert text.count("glareguard_pipeline_healthy{") == 2


def test_robot_list_from_a_settings_file_and_overrides(tmp_path: Any) -> None:
    from glareguard.settings import load_settings

    path = tmp_path / "monitor.yaml"
    path.write_text("robot_id: robot\nport: 8080\n", encoding="utf-8")
    s = load_settings(MonitorSettings, path, ["robot_ids=[robot1,robot2]"])
    assert (s.robot_id, s.robot_ids) == ("robot1", ["robot1", "robot2"])
    s = load_settings(MonitorSettings, path, ["robot_id=robot7"])
    assert (s.robot_id, s.robot_ids) == ("robot7", ["robot7"])
