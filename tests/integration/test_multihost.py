"""Robot and edge hosts made with network namespaces, joined by a veth, all links between them TLS.

Robot namespace: robot router, source (simulator), reliability (DRM-Net, ONNX Runtime), fusion, and a
robot-side costmap watcher. Edge namespace: edge router (dials the robot router over TLS), the one
fleet monitor (every robot of the plan; HTTP on the edge's loopback) and a costmap watcher that counts
sequence gaps and polls /health.

Two stand-alone tests first (namespace clean-up; the mTLS option: costmaps flow, a client with a
password but no certificate is refused). Then the tests run in file order on one deployment (module
fixture) and each leaves it healthy:
costmaps reach the edge; the edge monitor reports the robot's services; the one edge monitor watches
every robot of the deployment (``/robots``); security (no credentials,
plain TCP to the TLS port, the monitor's credentials forging a costmap); then the faults: link down
15 s, robot router killed and restarted, reliability service killed and restarted. Sequence gaps at
the edge subscriber are measured per phase and printed in the report at the end (``-s`` or ``-rA``).

Skipped with the reason when namespaces cannot be made (not root, no iproute2). The model is
``$GLAREGUARD_TEST_MODEL``, else the shipped ``glareguard/models/drm_net.onnx``, else the conftest's tiny
stand-in graph with the same contract (the test is about deployment, not model quality).
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from glareguard.deploy.harness import HarnessOptions, MultiHost
from glareguard.deploy.netns import EDGE_ADDR, ROBOT_ADDR, HostPair, namespace_support

pytestmark = [pytest.mark.slow]

RID = "robot1"
LEASE_MS = 3000
OUTAGE_S = 15.0
RATE_HZ = 10.0
REPORT: dict[str, Any] = {}


def poll(predicate: Any, timeout_s: float, what: str, h: MultiHost, poll_s: float = 0.1) -> float:
    """Seconds until ``predicate()`` is truthy; fails with the process logs after ``timeout_s``."""
    t0 = time.monotonic()
    while not predicate():
        if time.monotonic() - t0 > timeout_s:
            pytest.fail(f"timed out after {timeout_s} s waiting for {what}\n{h.logs()}")
        time.sleep(poll_s)  # polling interval of a deadline loop, not synchronisation
    return time.monotonic() - t0


def edge_view(h: MultiHost) -> dict[str, Any]:
    return h.robot_view(h.edge())


def robot_side(h: MultiHost) -> dict[str, Any]:
    return h.robot_view(h.robot())


def health(h: MultiHost) -> dict[str, Any]:
    return dict(h.edge().get("health") or {})


def healthy(h: MultiHost) -> bool:
    return health(h).get("status") == "ok"


def seq_of(view: dict[str, Any]) -> dict[str, Any]:
    return dict(view.get("seq") or {})


def last_seq(view: dict[str, Any]) -> int:
    return int(seq_of(view).get("last_seq") or -1)


def gap_delta(before: dict[str, Any], after: dict[str, Any]) -> dict[str, int]:
    b, a = seq_of(before), seq_of(after)
    return {k: int(a.get(k, 0)) - int(b.get(k, 0)) for k in ("received", "missing", "gap_events", "resets")}


@pytest.fixture(scope="module")
def deployment(tmp_path_factory: pytest.TempPathFactory, model_path: Path) -> Iterator[MultiHost]:
    reason = namespace_support()
    if reason is not None:
        pytest.skip(f"multi-host test needs network namespaces: {reason}")
    root = tmp_path_factory.mktemp("multihost")
    model = model_path  # conftest: $GLAREGUARD_TEST_MODEL, the shipped model, or a tiny stand-in
    with HostPair.create(root / "logs") as pair:
        h = MultiHost(
            pair,
            root,
            HarnessOptions(
                robot_id=RID,
                rate_hz=RATE_HZ,
                lease_ms=LEASE_MS,
                service_sets={
                    "reliability": [f"model_path={model}"],
                    "fusion": ["reliability_timeout_s=1.0"],
                    "monitor": ["heartbeat_stale_s=1.5"],
                },
            ),
        )
        h.start_all()
        try:
            poll(lambda: healthy(h), 120.0, "edge monitor /health ok after start-up", h)
            yield h
        finally:
            REPORT["exited"] = h.exited()
            print("\nmulti-host report:\n" + json.dumps(REPORT, indent=1, default=str))


# The stand-alone tests come first: they run before the module's deployment starts and competes for
# the two cores.


def test_namespaces_are_cleaned_up_after_close(tmp_path: Path) -> None:
    reason = namespace_support()
    if reason is not None:
        pytest.skip(reason)
    with HostPair.create(tmp_path / "logs") as pair:
        names = (pair.robot_ns, pair.edge_ns)
        proc = pair.spawn("sleeper", pair.robot_ns, [sys.executable, "-c", "import time; time.sleep(60)"])
        listed = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True, check=True).stdout
        assert all(n in listed for n in names)
    assert not proc.alive()
    listed = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True, check=True).stdout
    assert not any(n in listed.split() for n in names)


def test_mtls_carries_costmaps_and_refuses_a_client_without_certificate(tmp_path: Path) -> None:
    """The --mtls option: routers exchange certificates both ways; a password alone is not enough."""
    import numpy as np

    reason = namespace_support()
    if reason is not None:
        pytest.skip(f"multi-host test needs network namespaces: {reason}")
    frames = tmp_path / "frames.npz"
    costs = np.full((4, 240, 240), 255, np.uint8)
    costs[:, 60:180, 60:180] = 0
    np.savez_compressed(frames, costs=costs, origin=np.zeros((4, 2)), resolution_m=np.float64(0.05))
    with HostPair.create(tmp_path / "logs") as pair:
        h = MultiHost(pair, tmp_path, HarnessOptions(robot_id=RID, mtls=True))
        h.render()
        assert (
            json.loads(h.configs["edge-router"].read_text())["transport"]["link"]["tls"]["enable_mtls"]
            is True
        )
        h.start_robot_router()
        h.start_edge_router()
        pair.spawn(
            "replay",
            pair.robot_ns,
            [sys.executable, "-m", "glareguard", "deploy", "replay", "--config", str(h.configs[f"{RID}-fusion"]),
             "--robot", RID, "--frames", str(frames), "--rate", "10"],
        )  # fmt: skip
        h.start_watchers()
        poll(lambda: seq_of(edge_view(h)).get("received", 0) >= 5, 60.0, "costmaps at the edge over mTLS", h)
        ca = str(h.plan.tls_dir / "ca.pem")
        # the robot's own user and password from the robot host, but no certificate
        no_cert = _probe(
            h, "open", "--connect", f"tls/{EDGE_ADDR}:7443", "--ca", ca, "--user", f"{RID}-router",
            f"--password={h.password(f'{RID}-router')}", "--timeout-s", "2", ns=pair.robot_ns,
        )  # fmt: skip
        assert no_cert["opened"] is False, no_cert


def test_costmaps_reach_the_edge_over_tls(deployment: MultiHost) -> None:
    h = deployment
    start = last_seq(edge_view(h))
    poll(lambda: last_seq(edge_view(h)) >= start + 10, 10.0, "10 more costmaps at the edge", h)
    view = edge_view(h)
    assert view["bad_messages"] == 0
    assert view["latency_ms"]["p50"] is not None
    # The only link between the namespaces is the robot router's TLS session to the edge's listener.
    robot = json.loads(h.configs[f"{RID}-router"].read_text())
    assert robot["connect"]["endpoints"] == [f"tls/{EDGE_ADDR}:7443"]
    assert robot["listen"]["endpoints"] == ["tcp/127.0.0.1:7447"]
    REPORT["steady"] = {"edge_latency_ms": view["latency_ms"], "edge_bytes_per_s": view["bytes_per_s"]}


def test_edge_monitor_reports_the_robot_services(deployment: MultiHost) -> None:
    body = health(deployment)
    assert body["http_status"] == 200 and body["robot_id"] == RID
    for name in ("source", "reliability", "fusion"):
        entry = body["services"][name]
        assert entry["alive"] and entry["healthy"] and entry["state"] == "ok", (name, entry)
    assert body["fallback"] is False
    # fusion publishes a costmap for every frame and says how many went without a reliability map
    counters = body["services"]["fusion"]["counters"]
    assert counters["costmaps_out"] > 0 and counters["frames_without_reliability"] >= 0


def test_one_edge_monitor_watches_every_robot_of_the_deployment(deployment: MultiHost) -> None:
    """The harness runs the default edge layout: one monitor for the fleet (robot_ids = every robot
    of the plan), not one per robot. The harness has one robot host, so the test checks that robot
    and an id that is not in the deployment."""
    h = deployment
    fleet = [r.robot_id for r in h.plan.robots]
    assert fleet == [RID]
    argv = h.procs["monitor"].argv
    assert f"robot_ids=[{','.join(fleet)}]" in argv
    assert [n for n in h.procs if n.startswith("monitor")] == ["monitor"]
    status, robots = h.monitor_get("/robots")
    assert status == 200, robots
    assert robots["default"] == RID and sorted(robots["robots"]) == sorted(fleet)
    entry = robots["robots"][RID]
    assert entry["healthy"] is True and entry["stale"] is False and entry["fallback"] is False, entry
    assert entry["costmap_age_s"] is not None and entry["costmap_age_s"] < 2.0
    # the fleet /health (what the watcher polls) covers the same robots
    body = health(h)
    assert sorted(body["robots"]) == sorted(fleet) and body["unhealthy_robots"] == []
    # a robot that is not in the deployment is not watched: 404 naming the watched ones
    status, missing = h.monitor_get("/health?robot=robot-absent")
    assert status == 404 and missing["robots"] == fleet, missing
    assert "robot-absent" not in robots["robots"]


def _probe(h: MultiHost, *args: str, ns: str | None = None) -> dict[str, Any]:
    """The probe's result, run in ``ns`` (default: the edge host)."""
    done = h.pair.run(
        ns or h.pair.edge_ns, [sys.executable, "-m", "glareguard.deploy.probe", *args], timeout_s=30
    )
    assert done.returncode == 0, done.stderr
    return dict(json.loads(done.stdout.strip().splitlines()[-1]))


def test_client_without_credentials_is_refused(deployment: MultiHost) -> None:
    """At the edge's TLS port, from the robot host (the only listener between the hosts)."""
    h = deployment
    ca = str(h.plan.tls_dir / "ca.pem")
    tls, ns, user = f"tls/{EDGE_ADDR}:7443", h.pair.robot_ns, f"{RID}-router"
    refused = _probe(h, "open", "--connect", tls, "--ca", ca, ns=ns)
    assert refused["opened"] is False, refused
    wrong = _probe(h, "open", "--connect", tls, "--ca", ca, "--user", user, "--password", "not-it", ns=ns)
    assert wrong["opened"] is False, wrong
    # Control: the same probe with the robot router's real credentials is let in: the refusals are auth.
    ok = _probe(
        h, "open", "--connect", tls, "--ca", ca, "--user", user, f"--password={h.password(user)}", ns=ns
    )
    assert ok["opened"] is True, ok


def test_plain_tcp_to_the_tls_port_is_refused(deployment: MultiHost) -> None:
    h = deployment
    user = f"{RID}-router"
    plain = _probe(
        h, "open", "--connect", f"tcp/{EDGE_ADDR}:7443", "--user", user, f"--password={h.password(user)}",
        ns=h.pair.robot_ns,
    )  # fmt: skip
    assert plain["opened"] is False, plain
    # And the robot's plain-TCP service port is bound to its loopback, unreachable from the edge.
    fusion = f"{RID}-fusion"
    local = _probe(
        h, "open", "--connect", f"tcp/{ROBOT_ADDR}:7447", "--user", fusion, f"--password={h.password(fusion)}"
    )
    assert local["opened"] is False, local


def test_monitor_credentials_cannot_publish_a_costmap(deployment: MultiHost) -> None:
    h = deployment
    before = edge_view(h)
    key = f"glareguard/{RID}/costmap"
    forged = _probe(h, "publish", "--config", str(h.configs["edge-monitor"]), "--key", key, "--count", "20")
    assert forged["opened"] is True and forged["published"] == 20, forged  # let in, as the monitor
    # Real costmaps keep arriving after the forgery, and not one forged payload reached the watcher
    # (a forged payload does not decode: it would count as a bad message).
    end = last_seq(edge_view(h))
    poll(lambda: last_seq(edge_view(h)) >= end + 5, 10.0, "real costmaps after the forgery", h)
    after = edge_view(h)
    assert after["bad_messages"] == before["bad_messages"] == 0
    # The robot side never saw it either: the edge router dropped it.
    assert robot_side(h)["bad_messages"] == 0


def test_link_down_15s_robot_keeps_updating_edge_marks_stale_then_recovers(deployment: MultiHost) -> None:
    h = deployment
    pids = {n: p.popen.pid for n, p in h.procs.items()}
    edge_before, robot_before = edge_view(h), robot_side(h)
    t_down = time.monotonic()
    h.pair.set_link(False)
    try:
        # The edge notices within the lease: heartbeats go stale (monitor), then tokens drop (lease).
        stale_s = poll(
            lambda: health(h).get("status") == "degraded", LEASE_MS / 1000 + 1.0, "edge degraded", h
        )
        tokens_s = poll(
            lambda: not ({"source", "reliability", "fusion"} & set(edge_view(h)["alive"])),
            LEASE_MS / 1000 + 2.0,
            "robot liveliness tokens dropped at the edge",
            h,
        )
        robot_mid = robot_side(h)
        # Wait out the rest of the outage while checking the robot keeps going on its own.
        remaining = OUTAGE_S - (time.monotonic() - t_down)
        poll(lambda: time.monotonic() - t_down >= OUTAGE_S, remaining + 1.0, "end of outage", h, poll_s=0.5)
        robot_end = robot_side(h)
        edge_end = edge_view(h)
    finally:
        h.pair.set_link(True)
    t_up = time.monotonic()
    produced = last_seq(robot_end) - last_seq(robot_before)
    assert produced >= 0.6 * RATE_HZ * OUTAGE_S, f"robot made only {produced} costmaps in the outage"
    assert last_seq(robot_end) > last_seq(robot_mid)
    assert robot_end["slowdown"]["messages"] > robot_before["slowdown"]["messages"]  # trigger kept going
    assert last_seq(edge_end) <= last_seq(robot_before) + RATE_HZ * 1.5  # nothing crossed a dead link
    resume_s = poll(
        lambda: last_seq(edge_view(h)) > last_seq(robot_end), 20.0, "costmaps at the edge again", h
    )
    ok_s = poll(lambda: healthy(h), 20.0, "edge /health ok after link up", h)
    assert {n: p.popen.pid for n, p in h.procs.items()} == pids, "a process was restarted"
    assert not h.exited(), h.exited()
    REPORT["link_down"] = {
        "outage_s": OUTAGE_S,
        "lease_s": LEASE_MS / 1000,
        "edge_degraded_after_s": round(stale_s, 2),
        "edge_tokens_dropped_after_s": round(tokens_s, 2),
        "robot_costmaps_during_outage": produced,
        "robot_max_interarrival_s": robot_end["max_interarrival_s"],
        "edge_costmaps_resumed_after_link_up_s": round(resume_s, 2),
        "edge_health_ok_after_link_up_s": round(ok_s + resume_s, 2),
        "edge_seq_gaps": gap_delta(edge_before, edge_view(h)),
        "robot_seq_gaps": gap_delta(robot_before, robot_side(h)),
        "total_since_link_up_s": round(time.monotonic() - t_up, 2),
    }


def test_robot_router_killed_and_restarted(deployment: MultiHost) -> None:
    h = deployment
    edge_before = edge_view(h)
    router = h.procs["robot-router"]
    router.kill()
    poll(
        lambda: health(h).get("status") == "degraded",
        LEASE_MS / 1000 + 2.0,
        "edge degraded without robot router",
        h,
    )
    mark = last_seq(edge_view(h))
    t0 = time.monotonic()
    h.restart("robot-router")
    # Services (clients) and the edge router reconnect on their own.
    resume_s = poll(
        lambda: last_seq(edge_view(h)) > mark, 30.0, "costmaps at the edge after router restart", h
    )
    poll(lambda: healthy(h), 30.0, "edge /health ok after router restart", h)
    settled_robot_view(h)  # the robot-side watcher is back too: the next test starts from a quiet bus
    assert set(h.exited()) == set(), h.exited()
    REPORT["robot_router_restart"] = {
        "edge_costmaps_resumed_s": round(resume_s, 2),
        "edge_health_ok_s": round(time.monotonic() - t0, 2),
        "edge_seq_gaps": gap_delta(edge_before, edge_view(h)),
    }


def fusion_counters_after(h: MultiHost, t_mono: float, timeout_s: float = 10.0) -> dict[str, int]:
    """fusion's counters from a heartbeat the monitor received after ``t_mono`` (this host's monotonic
    clock, which the namespaces share). Asked of the monitor itself: the edge watcher's copy of
    ``/health`` is up to a poll interval old, and an age read from it is relative to that poll."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        asked = time.monotonic()
        _, body = h.monitor_get("/health")
        fusion = body.get("services", {}).get("fusion", {}) if isinstance(body, dict) else {}
        age = fusion.get("heartbeat_age_s")
        # the monitor measured ``age`` after ``asked``: the heartbeat arrived after asked - age
        if age is not None and asked - float(age) > t_mono:
            return dict(fusion["counters"])
        time.sleep(0.1)  # polling interval of a deadline loop
    pytest.fail(f"no fusion heartbeat newer than the robot-side view within {timeout_s} s\n{h.logs()}")


def settled_robot_view(h: MultiHost, costmaps: int = 3, timeout_s: float = 20.0) -> dict[str, Any]:
    """The robot-side watcher's view once it has received ``costmaps`` more costmaps than in a view
    written after this call. A gap is recorded when the first costmap after it arrives, and the watcher
    writes its file every quarter second: a view read just after a fault still lacks that fault's gap,
    which would then land in the next phase's window."""
    t_wall = time.time()
    first = poll(lambda: float(h.robot().get("t") or 0.0) > t_wall, timeout_s, "a robot-side view", h)
    start = last_seq(robot_side(h))
    poll(lambda: last_seq(robot_side(h)) >= start + costmaps, timeout_s - first, "robot-side costmaps", h)
    return robot_side(h)


def test_reliability_killed_fusion_falls_back_and_recovers(deployment: MultiHost) -> None:
    h = deployment
    # fusion's counters (from its last heartbeat, up to a period old) are read before the robot-side
    # view and again well after it, so fusion's window holds the robot's
    robot_before = settled_robot_view(h)
    fusion_before = health(h)["services"]["fusion"]["counters"]
    edge_before = edge_view(h)
    h.procs["reliability"].popen.send_signal(signal.SIGKILL)
    h.procs["reliability"].popen.wait(10)
    t0 = time.monotonic()
    degraded_s = poll(
        lambda: health(h).get("status") == "degraded" and health(h).get("fallback") is True,
        3.0,
        "/health degraded with fusion fallback within 3 s",
        h,
        poll_s=0.05,
    )
    # Fallback costmaps keep flowing to the edge meanwhile.
    mark = last_seq(edge_view(h))
    poll(lambda: last_seq(edge_view(h)) >= mark + 5, 10.0, "fallback costmaps at the edge", h)
    h.restart("reliability")
    recover_s = poll(
        lambda: healthy(h) and health(h).get("fallback") is False, 60.0, "recovery after restart", h
    )
    assert set(h.exited()) == set(), h.exited()
    # Every frame is accounted for: fusion published a costmap for it (with its map, a reused one, or
    # ungated in fallback) or counted it as not fused (no map within the reuse bounds before the
    # fallback timeout). The robot-side subscriber has no link in between, so a gap there that fusion
    # did not count would be a costmap lost on the way.
    end = last_seq(robot_side(h))
    poll(lambda: last_seq(robot_side(h)) >= end + 3, 10.0, "costmaps on the robot after recovery", h)
    robot_gaps = gap_delta(robot_before, robot_side(h))
    fusion_after = fusion_counters_after(h, time.monotonic())
    keys_ = (
        "frames_without_reliability",
        "frames_reliability_late",
        "fallback_frames",
        "frames_not_fused",
        "frames_reused_map",
        "frames_ungated",
        "frames_overwritten",
        "frames_in",
        "costmaps_out",
        "bad_messages",
    )
    without = {k: fusion_after.get(k, 0) - fusion_before.get(k, 0) for k in keys_}
    assert robot_gaps["resets"] == 0, robot_gaps
    # every costmap missing at the robot is a frame fusion counted as not fused (a few not-fused
    # frames may fall outside the robot's window, never the other way round), and fusion lost none
    assert 0 < robot_gaps["missing"] <= without["frames_not_fused"], json.dumps([robot_gaps, without])
    assert without["frames_overwritten"] == 0, without
    assert without["fallback_frames"] > 0 and without["frames_ungated"] >= without["fallback_frames"]
    assert without["frames_without_reliability"] >= sum(
        without[k] for k in ("frames_reliability_late", "fallback_frames")
    )
    REPORT["reliability_kill"] = {
        "degraded_after_s": round(degraded_s, 2),
        "recovered_after_restart_s": round(recover_s, 2),
        "edge_seq_gaps": gap_delta(edge_before, edge_view(h)),
        "robot_seq_gaps": robot_gaps,
        "fusion_frames_without_reliability": without,
        "since_kill_s": round(time.monotonic() - t0, 2),
    }
