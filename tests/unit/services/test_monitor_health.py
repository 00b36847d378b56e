"""Health rules of the monitor on a pure ``MonitorState`` with an explicit clock (``now``): ungated
costmaps, stale or missing costmaps, missing or not-ok services, fallback, and how /health, /robots
and /events name every reason."""

from __future__ import annotations

import json
import time
from typing import Any

import numpy as np
import pytest

from glareguard.schemas.messages import Costmap, Header, Heartbeat, SlowdownReason, SlowdownTrigger
from glareguard.services.monitor.app import create_app
from glareguard.services.monitor.settings import MonitorSettings
from glareguard.services.monitor.state import REASONS, FleetState, MonitorState
from tests.unit.services.test_monitor import get

RID = "r1"
SERVICES = ["source", "reliability", "fusion"]


def make_costmap(
    seq: int,
    gated: bool = True,
    method: str | None = None,
    fallback: bool = False,
    rid: str = RID,
    pose: tuple[float, float, float] | None = (0.5, 0.25, 0.0),
    map_seq: int | None = None,
    camera: str = "front",
) -> Costmap:
    """Costmap ``seq``; ``map_seq``: the frame whose reliability map gated it (None: not said)."""
    return Costmap(
        header=Header(robot_id=rid, seq=seq, stamp_ns=1_000_000 * seq),
        camera_id=camera,
        frame_id="odom",
        resolution_m=0.05,
        origin_xy_m=(0.0, 0.0),
        occupancy=np.zeros((4, 4), np.int8),
        costs=np.zeros((4, 4), np.uint8),
        method=method or ("drm_rgf" if gated else "validity_gating"),
        gated=gated,
        reliability_seq=map_seq,
        reliability_offset_ms=None if map_seq is None else 1.0 * abs(seq - map_seq),
        robot_pose=pose,
        fallback=fallback,
        low_reliability_ratio=0.0,
        degraded=False,
    )


def beat(state: MonitorState, now: float, states: dict[str, str] | None = None) -> None:
    """Every expected service alive with a fresh heartbeat at ``now`` (state ``ok`` unless given)."""
    for name in state.settings.expected_services:
        st = (states or {}).get(name, "ok")
        hb = Heartbeat(
            header=Header(robot_id=state.robot_id, seq=1, stamp_ns=1),
            service=name,
            state=st,
            detail="" if st == "ok" else "reliability maps stale",
            pid=1,
            uptime_s=1.0,
            period_s=0.5,
        )
        state.on_heartbeat(hb, now=now)
    state.set_alive(set(state.settings.expected_services))


def stream(state: MonitorState, t0: float, n: int, period_s: float, ungated_every: int = 0) -> float:
    """``n`` costmaps from ``t0`` at ``period_s``; every ``ungated_every``-th one ungated (0: none)."""
    t = t0
    for k in range(n):
        t = t0 + k * period_s
        gated = not (ungated_every and k % ungated_every == 0)
        state.on_costmap(make_costmap(k, gated=gated), received_ns=1_000_000 * k + 5_000_000, now=t)
    return t


@pytest.fixture
def state() -> MonitorState:
    return MonitorState(MonitorSettings(robot_id=RID))


def test_defaults_of_the_new_rules() -> None:
    s = MonitorSettings()
    assert (s.costmap_stale_s, s.gate_window_s, s.max_ungated_share) == (1.0, 1.0, 0.02)
    assert s.max_reused_share == 0.75
    assert set(REASONS) == {
        "ungated_frames",
        "reliability_reused",
        "costmap_stale",
        "no_costmap",
        "service_missing",
        "service_not_ok",
        "fallback",
    }


def test_all_gated_and_fresh_is_ok(state: MonitorState) -> None:
    beat(state, 100.0)
    last = stream(state, 99.0, 30, 1 / 30)
    h = state.health(now=last + 0.01)
    assert h["status"] == "ok", h
    assert h["reasons"] == [] and h["problems"] == []
    assert h["gated_share"] == 1.0 and h["costmaps_in_window"] == 30 and h["ungated_in_window"] == 0
    assert h["method"] == "drm_rgf" and h["gated"] is True


def reused_stream(state: MonitorState, t0: float, n: int, own_every: int, camera: str = "front") -> float:
    """``n`` costmaps at 30 Hz from ``t0``; every ``own_every``-th gated by its own map, the others by
    the newest of those (fusion's reuse); seq k is captured k ms after seq 0."""
    t = t0
    for k in range(n):
        t = t0 + k / 30
        own = k - k % own_every
        cm = make_costmap(k, map_seq=own, camera=camera)
        state.on_costmap(cm, received_ns=1_000_000 * k + 5_000_000, now=t)
    return t


def test_health_counts_costmaps_gated_by_a_reused_map(state: MonitorState) -> None:
    """Half the frames with their own map (the main job on a 2-core host): ok, and /health says so."""
    beat(state, 100.0)
    last = reused_stream(state, 99.0, 30, own_every=2)
    h = state.health(now=last + 0.01)
    assert h["status"] == "ok", h
    assert h["gated_share"] == 1.0
    assert (h["own_map_in_window"], h["reused_in_window"], h["reused_share"]) == (15, 15, 0.5)
    assert h["max_reliability_offset_ms"] == 1.0 and h["max_reused_share"] == 0.75
    cam = h["cameras"]["front"]
    assert (cam["own_map_in_window"], cam["reused_in_window"], cam["reused_share"]) == (15, 15, 0.5)


def test_mostly_reused_maps_are_degraded_and_say_so(state: MonitorState) -> None:
    """1 frame in 5 with its own map: every costmap gated, yet 80 % by another frame's map."""
    beat(state, 100.0)
    last = reused_stream(state, 99.0, 30, own_every=5)
    h = state.health(now=last + 0.01)
    assert h["status"] == "degraded"
    assert h["reasons"] == ["reliability_reused"]
    assert h["problems"] == [
        "24 of 30 costmaps in the last 1 s were gated by another frame's reliability map (up to 4 ms "
        "apart): the reliability service keeps up with too few frames; more than 75 % is not allowed"
    ]
    assert h["gated_share"] == 1.0 and h["reused_share"] == 0.8 and h["max_reliability_offset_ms"] == 4.0
    slow = state.slowdown(now=last + 0.01)
    assert slow["effective_active"] is True and "reliability_reused" in slow["effective_reasons"]


def test_reuse_is_not_counted_for_costmaps_that_do_not_say(state: MonitorState) -> None:
    """A method with no maps (a baseline) or an older fusion sends no reliability_seq: nothing reused."""
    beat(state, 100.0)
    last = stream(state, 99.0, 30, 1 / 30)
    h = state.health(now=last + 0.01)
    assert (h["own_map_in_window"], h["reused_in_window"], h["reused_share"]) == (0, 0, 0.0)
    assert h["max_reliability_offset_ms"] is None


def test_mostly_ungated_costmaps_are_degraded_and_say_so(state: MonitorState) -> None:
    """The overloaded host: most costmaps fused without a DRM-Net map, fusion not in fallback."""
    beat(state, 10.0)
    t = 9.0
    for k in range(420):
        t = 9.0 + k * (0.99 / 420)
        state.on_costmap(make_costmap(k, gated=k % 50 == 0), received_ns=0, now=t)
    h = state.health(now=t)
    assert h["status"] == "degraded"
    assert h["reasons"] == ["ungated_frames"]
    assert h["problems"] == [
        "411 of 420 costmaps in the last 1 s were fused without reliability gating "
        "(method validity_gating); more than 2 % is not allowed"
    ]
    assert h["gated_share"] == pytest.approx(9 / 420, abs=1e-4)
    assert h["costmaps_in_window"] == 420 and h["ungated_in_window"] == 411
    assert h["fallback"] is False and h["method"] == "validity_gating" and h["gated"] is False


def test_ungated_share_threshold_is_strictly_more_than_the_limit(state: MonitorState) -> None:
    beat(state, 5.0)
    last = stream(state, 4.5, 50, 0.01, ungated_every=50)  # 1 of 50 = 2 %: allowed
    assert state.health(now=last)["status"] == "ok"
    assert state.health(now=last)["gated_share"] == 0.98
    state.on_costmap(make_costmap(99, gated=False), received_ns=0, now=last + 0.001)  # 2 of 51
    h = state.health(now=last + 0.001)
    assert h["reasons"] == ["ungated_frames"] and h["ungated_in_window"] == 2


def test_ungated_frames_leave_the_window(state: MonitorState) -> None:
    beat(state, 3.0)
    stream(state, 2.0, 10, 0.01, ungated_every=1)  # 10 ungated at 2.00 .. 2.09
    assert state.health(now=2.1)["reasons"] == ["ungated_frames"]
    last = stream(state, 2.5, 30, 1 / 30)  # gated from 2.5 to ~3.47
    beat(state, last)
    h = state.health(now=last)
    assert h["status"] == "ok" and h["costmaps_in_window"] == 30 and h["gated_share"] == 1.0


def test_custom_window_and_share() -> None:
    st = MonitorState(MonitorSettings(robot_id=RID, gate_window_s=0.5, max_ungated_share=0.5))
    beat(st, 1.0)
    last = stream(st, 0.6, 10, 0.04, ungated_every=2)  # 5 of 10 ungated: exactly the limit
    h = st.health(now=last)
    assert h["status"] == "ok" and h["gated_share"] == 0.5 and h["gate_window_s"] == 0.5


def test_stale_and_missing_costmap(state: MonitorState) -> None:
    beat(state, 0.0)
    h = state.health(now=0.0)
    assert h["reasons"] == ["no_costmap"] and h["gated_share"] is None and h["method"] is None
    state.on_costmap(make_costmap(1), received_ns=0, now=0.1)
    beat(state, 1.2)
    assert state.health(now=1.05)["status"] == "ok"
    h = state.health(now=1.2)  # 1.1 s > costmap_stale_s 1.0
    assert h["status"] == "degraded" and h["reasons"] == ["costmap_stale"]
    assert h["problems"] == ["last costmap 1.1 s ago (limit 1 s)"]
    assert h["costmaps_in_window"] == 0 and h["gated_share"] is None
    assert h["method"] == "drm_rgf"  # the latest one, stale or not


def test_missing_stale_and_not_ok_services(state: MonitorState) -> None:
    state.on_costmap(make_costmap(1), received_ns=0, now=10.0)
    h = state.health(now=10.0)
    assert h["reasons"] == ["service_missing"]
    assert "fusion: no liveliness token" in h["problems"] and "source: no heartbeat yet" in h["problems"]
    assert h["services"]["fusion"]["reasons"] == ["service_missing"]
    beat(state, 10.0, states={"fusion": "fallback"})
    h = state.health(now=10.0)
    assert h["reasons"] == ["service_not_ok"]
    assert h["problems"] == ["fusion: state fallback: reliability maps stale"]
    beat(state, 10.0)
    state.on_costmap(make_costmap(2), received_ns=0, now=12.0)
    h = state.health(now=12.5)  # heartbeats 2.5 s old > max(2 s, 3 x 0.5 s)
    assert h["reasons"] == ["service_missing"]
    assert all(e["reasons"] == ["service_missing"] for e in h["services"].values())
    assert "reliability: heartbeat stale (2.5 s > 2.0 s)" in h["problems"]


def test_fallback_and_every_reason_at_once(state: MonitorState) -> None:
    beat(state, 1.0, states={"fusion": "fallback"})
    state.set_alive({"source", "fusion"})  # reliability died
    for k in range(5):
        state.on_costmap(make_costmap(k, gated=False, fallback=True), received_ns=0, now=1.0 + 0.01 * k)
    h = state.health(now=1.05)
    assert h["reasons"] == ["fallback", "ungated_frames", "service_missing", "service_not_ok"]
    assert h["fallback"] is True and h["gated_share"] == 0.0
    assert len(h["problems"]) == 4
    later = state.health(now=3.0)
    assert later["reasons"][0] == "costmap_stale" and "ungated_frames" not in later["reasons"]


def test_fleet_health_names_every_robots_reasons() -> None:
    fleet = FleetState(MonitorSettings(robot_ids=["a", "b"], expected_services=["fusion"]))
    for rid, gated in (("a", True), ("b", False)):
        beat(fleet.robots[rid], 5.0)
        fleet.robots[rid].on_costmap(make_costmap(1, gated=gated, rid=rid), received_ns=0, now=5.0)
    body = fleet.health(now=5.1)
    assert body["status"] == "degraded" and body["unhealthy_robots"] == ["b"]
    assert body["reasons"] == ["ungated_frames"]
    assert body["problems"][0].startswith("b: 1 of 1 costmaps in the last 1 s were fused without")
    summary = fleet.summary(now=5.1)
    assert summary["a"]["gated_share"] == 1.0 and summary["a"]["reasons"] == []
    assert summary["b"]["gated_share"] == 0.0 and summary["b"]["reasons"] == ["ungated_frames"]
    assert summary["b"]["method"] == "validity_gating" and summary["b"]["costmaps_in_window"] == 1


def test_http_health_robots_and_events_carry_the_reasons() -> None:
    settings = MonitorSettings(robot_id=RID, expected_services=["fusion"])
    state = MonitorState(settings)
    app = create_app(state)
    state.on_costmap(make_costmap(1, gated=False), received_ns=0)  # arrival: now (monotonic clock)
    beat(state, time.monotonic())
    r = get(app, "/health")
    assert r.status_code == 503
    body: dict[str, Any] = r.json()
    assert body["status"] == "degraded" and body["reasons"] == ["ungated_frames"]
    assert body["gated_share"] == 0.0 and body["costmaps_in_window"] == 1
    assert body["method"] == "validity_gating" and body["gated"] is False
    assert get(app, f"/health?robot={RID}").json()["reasons"] == ["ungated_frames"]
    summary = get(app, "/robots").json()["robots"][RID]
    assert summary["healthy"] is False and summary["reasons"] == ["ungated_frames"]
    assert summary["gated_share"] == 0.0
    events = get(app, "/events?limit=1").text
    snap = json.loads(events.split("data: ", 1)[1])
    assert snap["status"] == "degraded" and snap["reasons"] == ["ungated_frames"]
    assert snap["gated_share"] == 0.0 and snap["method"] == "validity_gating"
    assert snap["problems"][0].startswith("1 of 1 costmaps")
    # the dashboard's per-camera table: the one camera, its gated share and count
    cam = snap["cameras"]["front"]
    assert cam["gated_share"] == 0.0 and cam["costmaps_in_window"] == 1 and cam["healthy"] is True
    meta = get(app, "/costmap").json()
    assert meta["gated"] is False and meta["robot_pose"] == [0.5, 0.25, 0.0] and meta["frame_id"] == "odom"


def trigger(
    active: bool, reason: SlowdownReason = "clear", ratio: float = 1e-12, ungated: float = 0.0
) -> SlowdownTrigger:
    return SlowdownTrigger(
        header=Header(robot_id=RID, seq=3, stamp_ns=1),
        active=active,
        reason=reason,
        ratio=ratio,
        ungated_share=ungated,
        on_threshold=0.3,
        off_threshold=0.2,
    )


def test_effective_slowdown_is_on_when_health_is_degraded_even_if_fusion_says_clear(
    state: MonitorState,
) -> None:
    """Today's failure: fusion's trigger says clear (ratio 1e-12) while most maps are ungated."""
    beat(state, 2.0)
    stream(state, 1.5, 20, 0.02, ungated_every=2)
    state.on_slowdown(trigger(False), now=1.9)
    sd = state.slowdown(now=1.95)
    assert sd["known"] is True and sd["active"] is False and sd["reason"] == "clear"  # fusion's, as sent
    assert sd["ratio"] == 1e-12 and sd["ungated_share"] == 0.0 and sd["age_s"] == pytest.approx(0.05)
    assert sd["effective_active"] is True and sd["effective_reasons"] == ["ungated_frames"]
    assert sd["health_status"] == "degraded"


def test_effective_slowdown_follows_an_active_trigger_and_clears_with_both(state: MonitorState) -> None:
    beat(state, 2.0)
    last = stream(state, 1.5, 20, 0.02)
    state.on_slowdown(trigger(True, "low_reliability", ratio=0.4), now=last)
    sd = state.slowdown(now=last)
    assert sd["effective_active"] is True and sd["effective_reasons"] == ["low_reliability"]
    state.on_slowdown(trigger(True, "ungated_frames", ungated=0.5), now=last)
    state.on_costmap(make_costmap(50, gated=False), received_ns=0, now=last)
    sd = state.slowdown(now=last)
    assert sd["effective_reasons"] == ["ungated_frames"]  # fusion's and the monitor's, once
    assert sd["ungated_share"] == 0.5
    assert [t["reason"] for t in sd["transitions"]] == ["low_reliability", "ungated_frames"]
    fresh = stream(state, last + 1.1, 30, 0.01)
    state.on_slowdown(trigger(False), now=fresh)
    sd = state.slowdown(now=fresh)
    assert sd["active"] is False and sd["effective_active"] is False and sd["effective_reasons"] == []


def test_effective_slowdown_without_any_trigger(state: MonitorState) -> None:
    sd = state.slowdown(now=1.0)
    assert sd["known"] is False and sd["active"] is None
    assert sd["effective_active"] is True
    assert sd["effective_reasons"] == ["no_costmap", "service_missing"]


def test_http_slowdown_keeps_fusions_fields_and_adds_the_effective_ones() -> None:
    state = MonitorState(MonitorSettings(robot_id=RID, expected_services=["fusion"]))
    app = create_app(state)
    beat(state, time.monotonic())
    state.on_costmap(make_costmap(1, gated=False), received_ns=0)
    state.on_slowdown(trigger(False))
    sd = get(app, "/slowdown").json()
    for key in ("known", "active", "reason", "ratio", "on_threshold", "off_threshold", "seq", "transitions"):
        assert key in sd, key
    assert sd["active"] is False and sd["reason"] == "clear"
    assert sd["effective_active"] is True and sd["effective_reasons"] == ["ungated_frames"]
    snap = json.loads(get(app, "/events?limit=1").text.split("data: ", 1)[1])
    assert snap["slowdown_active"] is False and snap["effective_active"] is True
    assert snap["effective_reasons"] == ["ungated_frames"] and snap["slowdown_reason"] == "clear"
