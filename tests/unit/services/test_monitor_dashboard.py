"""The dashboard page and the demo feeder behind scripts/screenshot-dashboard (no browser needed)."""

from __future__ import annotations

import json

import pytest

from glareguard.services.monitor.app import create_app
from glareguard.services.monitor.dashboard import DASHBOARD_HTML
from glareguard.services.monitor.demo import DemoFeeder
from glareguard.services.monitor.settings import MonitorSettings
from glareguard.services.monitor.state import FleetState
from tests.unit.services.test_monitor import get


def test_page_shows_state_reasons_method_gated_share_and_effective_slowdown() -> None:
    for field in (
        "d.status",
        "d.reasons",
        "d.problems",
        "d.method",
        "d.gated_share",
        "d.ungated_in_window",
        "d.effective_active",
        "d.effective_reasons",
        "d.slowdown_reason",
        "d.cameras",  # one row per camera of the rig: fresh or stale, gated share
    ):
        assert field in DASHBOARD_HTML, field
    assert 'id="banner"' in DASHBOARD_HTML and "#banner.degraded{background:#b71c1c}" in DASHBOARD_HTML
    assert "EventSource" in DASHBOARD_HTML and "poll" in DASHBOARD_HTML
    assert "NO DATA" in DASHBOARD_HTML  # a page that stops getting events says so
    assert "innerHTML" not in DASHBOARD_HTML  # service text goes in as text, never as markup


@pytest.mark.parametrize(("scenario", "status"), [("ok", "ok"), ("ungated", "degraded")])
def test_demo_feeder_drives_the_monitor_like_a_pipeline(scenario: str, status: str) -> None:
    fleet = FleetState(MonitorSettings(robot_id="robot1"))
    feeder = DemoFeeder(fleet, scenario)
    for k in range(31):
        feeder.step(100.0 + k / 30)
    h = fleet.default.health(now=101.0)
    assert h["status"] == status, h["problems"]
    assert h["costmaps_in_window"] == 30
    if scenario == "ungated":
        assert h["reasons"] == ["ungated_frames"] and h["gated_share"] < 0.5
        sd = fleet.default.slowdown(now=101.0)
        assert sd["active"] is False and sd["ratio"] == 1e-12  # what fusion claims ...
        assert sd["effective_active"] is True  # ... and what the monitor says
    cm = fleet.default.costmap()
    assert cm is not None and cm.robot_pose is not None and cm.frame_id == "odom"
    app = create_app(fleet)
    assert get(app, "/").status_code == 200
    snap = json.loads(get(app, "/events?limit=1").text.split("data: ", 1)[1])
    assert snap["method"] in ("drm_rgf", "validity_gating")
    with pytest.raises(ValueError):
        DemoFeeder(fleet, "nope")
