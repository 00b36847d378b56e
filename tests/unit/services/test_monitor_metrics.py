"""/metrics through prometheus_client: parsed back with prometheus_client.parser, every sample labelled
with its robot, latency in seconds, and ``promtool check metrics`` clean (when promtool is installed)."""

from __future__ import annotations

import shutil
import subprocess
import time

import numpy as np
import pytest
from prometheus_client.parser import text_string_to_metric_families

from glareguard.schemas.messages import Costmap, Header, SlowdownTrigger
from glareguard.services.monitor.app import create_app
from glareguard.services.monitor.metrics import exposition
from glareguard.services.monitor.settings import MonitorSettings
from glareguard.services.monitor.state import REASONS, FleetState
from tests.unit.services.test_monitor import get
from tests.unit.services.test_monitor_health import beat, make_costmap

ROBOTS = ["robot1", "robot2"]


def samples(text: str) -> dict[tuple[str, frozenset[tuple[str, str]]], float]:
    """Every sample of an exposition as ``{(name, labels): value}``, via prometheus_client's parser."""
    out: dict[tuple[str, frozenset[tuple[str, str]]], float] = {}
    for family in text_string_to_metric_families(text):
        for s in family.samples:
            key = (s.name, frozenset(s.labels.items()))
            assert key not in out, f"duplicate sample {key}"
            out[key] = float(s.value)
    return out


def value(text: str, name: str, **labels: str) -> float | None:
    return samples(text).get((name, frozenset(labels.items())))


def _fleet(now: float) -> FleetState:
    """Two robots: robot1 healthy with latency samples, every other costmap gated by the previous frame's
    map; robot2 mostly ungated with an active trigger."""
    fleet = FleetState(MonitorSettings(robot_ids=ROBOTS))
    for k, (rid, st) in enumerate(fleet.robots.items()):
        beat(st, now)
        for seq in range(10):
            if rid == "robot1":
                cm = make_costmap(seq, rid=rid, map_seq=seq - seq % 2)
            else:
                cm = make_costmap(seq, gated=seq % 3 == 0, rid=rid)
            cm = cm.model_copy(
                update={
                    "header": Header(
                        robot_id=rid, seq=seq, stamp_ns=10**9, timings_ms={"fusion.update": 2.0 + k}
                    )
                }
            )
            st.on_costmap(cm, received_ns=10**9 + 25_000_000, now=now - 0.5 + 0.05 * seq)
        st.on_slowdown(
            SlowdownTrigger(
                header=Header(robot_id=rid, seq=9, stamp_ns=1),
                active=rid == "robot2",
                reason="ungated_frames" if rid == "robot2" else "clear",
                ratio=1e-12,
                ungated_share=0.6 if rid == "robot2" else 0.0,
                on_threshold=0.3,
                off_threshold=0.2,
            ),
            now=now,
        )
    return fleet


def test_exposition_parses_and_every_sample_names_its_robot() -> None:
    now = 1000.0
    text = exposition(_fleet(now), now=now)
    got = samples(text)
    names = {name for name, _ in got}
    for name, labels in got:
        if name != "glareguard_fleet_healthy":
            assert dict(labels).get("robot") in ROBOTS, (name, labels)
    assert value(text, "glareguard_fleet_healthy") == 0.0
    assert value(text, "glareguard_pipeline_healthy", robot="robot1") == 1.0
    assert value(text, "glareguard_pipeline_healthy", robot="robot2") == 0.0
    assert value(text, "glareguard_gated_share", robot="robot1") == 1.0
    assert value(text, "glareguard_gated_share", robot="robot2") == pytest.approx(0.4)
    assert value(text, "glareguard_costmaps_in_window", robot="robot2") == 10.0
    assert value(text, "glareguard_ungated_costmaps_in_window", robot="robot2") == 6.0
    assert value(text, "glareguard_reused_map_costmaps_in_window", robot="robot1") == 5.0
    assert value(text, "glareguard_reliability_offset_max_seconds", robot="robot1") == pytest.approx(0.001)
    assert value(text, "glareguard_reused_map_costmaps_in_window", robot="robot2") == 0.0
    assert value(text, "glareguard_reliability_offset_max_seconds", robot="robot2") is None  # said by none
    for reason in REASONS:
        want = 1.0 if reason == "ungated_frames" else 0.0
        assert value(text, "glareguard_health_reason", robot="robot2", reason=reason) == want
        assert value(text, "glareguard_health_reason", robot="robot1", reason=reason) == 0.0
    # latency in seconds, labelled percentile (no quantile label on a gauge, no "ms" in a name)
    assert value(
        text, "glareguard_latency_seconds", robot="robot2", stage="fusion.update", percentile="99"
    ) == pytest.approx(0.003)
    assert value(
        text, "glareguard_latency_seconds", robot="robot1", stage="end_to_end", percentile="50"
    ) == pytest.approx(0.025)
    assert value(text, "glareguard_latency_window_samples", robot="robot1", stage="end_to_end") == 10.0
    assert not any("quantile" in dict(labels) for _, labels in got)
    assert not any(n.endswith("_ms") for n in names)
    # fusion's trigger as sent, and the effective slow-down beside it
    assert value(text, "glareguard_slowdown_active", robot="robot1") == 0.0
    assert value(text, "glareguard_slowdown_effective_active", robot="robot1") == 0.0
    assert value(text, "glareguard_slowdown_active", robot="robot2") == 1.0
    assert value(text, "glareguard_slowdown_ungated_share", robot="robot2") == pytest.approx(0.6)
    assert value(text, "glareguard_low_reliability_ratio", robot="robot1") == 1e-12
    assert (
        value(
            text,
            "glareguard_costmap_info",
            robot="robot2",
            method="drm_rgf",
            frame_id="odom",
            gated="true",
        )
        == 1.0
    )  # robot2's latest (seq 9) was gated
    assert value(text, "glareguard_monitor_messages_total", robot="robot1", kind="costmaps_received") == 10.0
    # each family is declared once, with both robots' samples
    assert text.count("# TYPE glareguard_pipeline_healthy gauge") == 1
    assert text.count("# TYPE glareguard_monitor_messages_total counter") == 1


def test_metrics_endpoint_serves_the_same_exposition() -> None:
    fleet = FleetState(MonitorSettings(robot_id="solo", expected_services=["fusion"]))
    app = create_app(fleet)
    r = get(app, "/metrics")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/plain; version=0.0.4")
    text = r.text
    assert value(text, "glareguard_pipeline_healthy", robot="solo") == 0.0
    assert value(text, "glareguard_health_reason", robot="solo", reason="no_costmap") == 1.0
    assert value(text, "glareguard_gated_share", robot="solo") is None  # no costmap in the window
    assert value(text, "glareguard_slowdown_effective_active", robot="solo") == 1.0
    st = fleet.default
    beat(st, time.monotonic())
    st.on_costmap(make_costmap(1, rid="solo"), received_ns=time.time_ns())
    text = get(app, "/metrics").text
    assert value(text, "glareguard_pipeline_healthy", robot="solo") == 1.0
    assert value(text, "glareguard_gated_share", robot="solo") == 1.0
    assert value(text, "glareguard_fleet_healthy") == 1.0


@pytest.mark.skipif(
    shutil.which("promtool") is None, reason="promtool not installed (apt-get install prometheus)"
)
def test_promtool_check_metrics_finds_no_problem() -> None:
    now = 50.0
    fleet = _fleet(now)
    # robot2 also gets a never-seen service and bad messages: more families and labels to lint
    fleet.robots["robot2"].count("bad_messages", 3)
    text = exposition(fleet, now=now)
    assert "glareguard_latency_seconds" in text
    proc = subprocess.run(
        ["promtool", "check", "metrics"], input=text, capture_output=True, text=True, timeout=60, check=False
    )
    assert proc.returncode == 0 and proc.stdout.strip() == "" and proc.stderr.strip() == "", (
        proc.returncode,
        proc.stdout,
        proc.stderr,
    )


def test_a_costmap_of_no_pose_still_exposes() -> None:
    fleet = FleetState(MonitorSettings(robot_id="r", expected_services=[]))
    fleet.default.on_costmap(
        Costmap(
            header=Header(robot_id="r", seq=1, stamp_ns=1),
            resolution_m=0.1,
            origin_xy_m=(0.0, 0.0),
            occupancy=np.zeros((1, 1), np.int8),
            costs=np.zeros((1, 1), np.uint8),
            method="validity_gating",
            gated=False,
            low_reliability_ratio=0.0,
            degraded=False,
        ),
        received_ns=1,
        now=1.0,
    )
    text = exposition(fleet, now=1.0)
    assert value(text, "glareguard_gated_share", robot="r") == 0.0
    assert value(text, "glareguard_health_reason", robot="r", reason="ungated_frames") == 1.0
