"""Least privilege across a fleet (issue 19): the multi-host namespace test's attacks with stolen
credentials, on two robot hosts and one edge host (network namespaces, one veth per robot, the
generated deployment unchanged, every router and client at zenoh ``trace`` through the project's log
filter).

The attacker uses the project's probe (``glareguard.deploy.probe``, a plain zenoh client with chosen
credentials) from the host it would sit on, and every attack has a control that shows the same probe
gets the data when the credentials are the right ones, so a refusal is the ACL's or the handshake's and
not a dead stream. Robot1's router also opens a plain TCP port on its veth (``LEAK_PORT``), as an
operator's mistake would, so that attack 1 reaches its router and the ACL's loopback binding, not the
absence of a listener, is what refuses it.

Attacks and what is expected (the test prints every result as ``least-privilege report``):

1. a robot service's password (``robot1-reliability``) from the edge host: 0 raw ``rgbd`` frames
   through robot1's leaked port, refused at the edge's TLS port (not a user there), nothing listens on
   robot1's address for TLS; the edge viewer's password from a robot host: 0 costmaps.
2. robot1's own credentials (its router's user and password, its certificate) against robot2: robot2's
   router accepts nothing from another host (no TLS listener, loopback port unreachable), and at the
   edge robot1's link reads 0 of robot2's costmaps and forges none of them.
3. under mTLS: robot2's password with a CA-signed certificate of another name (robot1's, the edge's)
   forges none of robot2's costmaps and reads none; a password without a certificate is refused at
   session open.

And no password of the deployment appears in any process log.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from glareguard.deploy.netns import Fleet, namespace_support
from glareguard.deploy.watch import read_stats

pytestmark = [pytest.mark.slow]

RATE_HZ = 10.0
LEAK_PORT = 7449
N = 10  # frames an attacker waits for
LISTEN_S = 4.0  # how long an attacker listens (a deadline, stopped early by N samples)
REPORT: dict[str, Any] = {}


@dataclass
class Deployment:
    fleet: Fleet
    root: Path
    plan: Any
    configs: dict[str, Path]
    stats: Path

    @property
    def r1(self) -> Any:
        return self.fleet.robots[0]

    @property
    def r2(self) -> Any:
        return self.fleet.robots[1]

    def config(self, name: str) -> dict[str, Any]:
        return dict(json.loads(self.configs[name].read_text()))

    def usrpwd(self, name: str) -> tuple[str, str]:
        auth = self.config(name)["transport"]["auth"]["usrpwd"]
        return str(auth["user"]), str(auth["password"])

    def tls(self, name: str) -> list[str]:
        return [
            "--ca",
            str(self.plan.tls_dir / "ca.pem"),
            "--cert",
            str(self.plan.tls_dir / f"{name}.pem"),
            "--key-file",
            str(self.plan.tls_dir / f"{name}.key"),
        ]

    def edge_view(self, rid: str) -> dict[str, Any]:
        return dict(((read_stats(self.stats) or {}).get("robots") or {}).get(rid) or {})

    def logs(self) -> str:
        return "\n".join(f"--- {p.name}\n{p.log_tail(800)}" for p in self.fleet.procs)


def _frames(path: Path) -> Path:
    import numpy as np

    costs = np.full((4, 120, 120), 255, np.uint8)
    costs[:, 30:90, 30:90] = 0
    np.savez_compressed(path, costs=costs, origin=np.zeros((4, 2)), resolution_m=np.float64(0.05))
    return path


def _wait(predicate: Any, timeout_s: float, what: str, d: Deployment) -> None:
    t0 = time.monotonic()
    while not predicate():
        if time.monotonic() - t0 > timeout_s:
            pytest.fail(f"timed out after {timeout_s} s waiting for {what}\n{d.logs()}")
        time.sleep(0.1)  # polling interval of a deadline loop, not synchronisation


@contextmanager
def fleet_deployment(tmp_path: Path, mtls: bool) -> Iterator[Deployment]:
    from glareguard.deploy.certs import HostSpec, make_dev_pki
    from glareguard.deploy.zenoh_config import DeploymentPlan, EdgeHost, RobotHost, host_specs, render_all

    reason = namespace_support()
    if reason is not None:
        pytest.skip(f"multi-host test needs network namespaces: {reason}")
    with Fleet.create(2, tmp_path / "logs") as fleet:
        plan = DeploymentPlan(
            root=tmp_path,
            robots=[
                RobotHost(robot_id=f"robot{r.index}", address=r.robot_addr, edge_address=r.edge_addr)
                for r in fleet.robots
            ],
            edge=EdgeHost(name="edge", address=fleet.robots[0].edge_addr),
            mtls=mtls,
            lease_ms=3000,
        )
        specs = [HostSpec.parse(f"{n}={','.join(a)}") for n, a in host_specs(plan)]
        make_dev_pki(plan.tls_dir, specs, ca_dir=plan.ca_dir)
        configs = render_all(plan)
        d = Deployment(fleet, tmp_path, plan, configs, tmp_path / "edge-watch.json")
        # Routers and probes log at trace, the long-running clients at debug (trace there would load the
        # two cores for nothing: their configuration line, the one that held a password, is at debug),
        # all through the project's filter; the log check below reads every log.
        env = {"OPENBLAS_NUM_THREADS": "1", "PYTHONUNBUFFERED": "1", "RUST_LOG": "debug"}
        router_env = {**env, "RUST_LOG": "trace"}
        gg = [sys.executable, "-m", "glareguard"]
        frames = _frames(tmp_path / "frames.npz")
        leak = f'listen/endpoints=["tcp/127.0.0.1:7447","tcp/{d.r1.robot_addr}:{LEAK_PORT}"]'
        fleet.spawn(
            "edge-router",
            fleet.edge_ns,
            [*gg, "router", "--config", str(configs["edge-router"]), "--zenoh-log", "trace"],
            router_env,
        )
        for link in fleet.robots:
            rid = f"robot{link.index}"
            extra = ["--set", leak] if link.index == 1 else []
            fleet.spawn(
                f"{rid}-router",
                link.ns,
                [*gg, "router", "--config", str(configs[f"{rid}-router"]), "--zenoh-log", "trace", *extra],
                router_env,
            )
            fleet.spawn(
                f"{rid}-replay",
                link.ns,
                [
                    *gg,
                    "deploy",
                    "replay",
                    "--config",
                    str(configs[f"{rid}-fusion"]),
                    "--robot",
                    rid,
                    "--frames",
                    str(frames),
                    "--rate",
                    str(RATE_HZ),
                ],
                env,
            )
        # robot1's raw frames: what its source publishes (payload content does not matter here)
        fleet.spawn(
            "robot1-rgbd",
            d.r1.ns,
            [
                sys.executable,
                "-m",
                "glareguard.deploy.probe",
                "publish",
                "--config",
                str(configs["robot1-source"]),
                "--key",
                "glareguard/robot1/rgbd",
                "--count",
                "100000",
                "--period-s",
                "0.05",
                "--timeout-s",
                "30",
            ],
            env,
        )
        fleet.spawn(
            "edge-watch",
            fleet.edge_ns,
            [
                *gg,
                "deploy",
                "watch",
                "--config",
                str(configs["edge-viewer"]),
                "--robot",
                "robot1",
                "--robot",
                "robot2",
                "--out",
                str(d.stats),
                "--interval-s",
                "0.25",
            ],
            env,
        )
        _wait(
            lambda: all(d.edge_view(r).get("seq", {}).get("received", 0) >= 5 for r in ("robot1", "robot2")),
            90.0,
            "both robots' costmaps at the edge",
            d,
        )
        yield d


def probes(d: Deployment, *calls: tuple[str, str, list[str]]) -> dict[str, dict[str, Any]]:
    """Run probes at once: (label, namespace, probe args) -> the probe's JSON result."""
    running = {
        label: subprocess.Popen(
            ["ip", "netns", "exec", ns, sys.executable, "-m", "glareguard.deploy.probe", *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env={**os.environ, "RUST_LOG": "trace"},
        )
        for label, ns, args in calls
    }
    out = {}
    for label, proc in running.items():
        stdout, stderr = proc.communicate(timeout=60)
        assert proc.returncode == 0, (label, stderr[-2000:])
        # zenoh's trace log shares stdout: the result is the probe's one JSON line; the rest is kept
        # with the other logs for the password check
        n = len(list(d.fleet.log_dir.glob("probe-*.log")))
        (d.fleet.log_dir / f"probe-{n}.log").write_text(stdout + stderr)
        # a log record can follow the JSON on the same line (two writers, one stream): decode the JSON
        # object the line starts with and ignore what trails it
        line = next(x for x in reversed(stdout.splitlines()) if x.startswith('{"action"'))
        out[label] = dict(json.JSONDecoder().raw_decode(line)[0])
    return out


def _probe(verb: str, key: str, user: tuple[str, str], connect: str, count: int, *extra: str) -> list[str]:
    return [
        verb,
        "--connect",
        connect,
        "--key",
        key,
        "--user",
        user[0],
        # one argument with "=": a generated password may begin with "-", which argparse would take
        # for an option if it came as its own argument
        f"--password={user[1]}",
        "--count",
        str(count),
        *extra,
    ]


def listen(key: str, user: tuple[str, str], connect: str, *extra: str) -> list[str]:
    return _probe("subscribe", key, user, connect, N, "--duration-s", str(LISTEN_S), *extra)


def forge(key: str, user: tuple[str, str], connect: str, *extra: str) -> list[str]:
    return _probe("publish", key, user, connect, 20, "--period-s", "0.02", *extra)


def received(result: dict[str, Any]) -> str:
    """'opened, 0 of 10' / 'refused at session open' for the report."""
    if not result["opened"]:
        return f"refused at session open ({result.get('error', '')[:80]})"
    if "received" in result:
        return f"session opened, {result['received']} of {N} received"
    return f"session opened, {result.get('published')} puts sent"


def bad(d: Deployment, rid: str) -> int:
    return int(d.edge_view(rid).get("bad_messages", 0))


def delivered(d: Deployment, rid: str, before: int = 0) -> int:
    """Forged payloads the edge's subscriber counted for ``rid`` (a control): waits for the first, then
    up to 2 s for all 20. The first puts of a new session can go before it learns of the subscriber
    and are dropped at the publisher, so fewer than 20 is normal."""
    _wait(lambda: bad(d, rid) > before, 10.0, "the control's forged costmaps at the edge", d)
    deadline = time.monotonic() + 2.0
    while bad(d, rid) - before < 20 and time.monotonic() < deadline:
        time.sleep(0.1)  # polling interval of a deadline loop
    return bad(d, rid) - before


def assert_no_password_in_logs(d: Deployment) -> None:
    passwords = {p.read_text().strip() for p in d.plan.credentials_dir.glob("*.password")}
    assert passwords
    logs = list(d.fleet.log_dir.glob("*.log"))
    leaked = {log.name for log in logs for pw in passwords if pw in log.read_text(errors="replace")}
    sizes = {log.name: log.stat().st_size for log in logs}
    assert not leaked, leaked
    assert sizes["edge-router.log"] > 10_000, sizes  # trace really was on: the check read real logs
    REPORT.setdefault("logs", {})["bytes_scanned_at_trace"] = sum(sizes.values())


def test_stolen_credentials_open_nothing_beyond_their_host(tmp_path: Path) -> None:
    with fleet_deployment(tmp_path, mtls=False) as d:
        r1, r2, edge = d.r1, d.r2, d.fleet.edge_ns
        edge_tls = f"tls/{r1.edge_addr}:7443"
        ca = ["--ca", str(d.plan.tls_dir / "ca.pem")]
        reliability = d.usrpwd("robot1-reliability")
        robot1 = d.usrpwd("robot1-router")
        viewer = d.usrpwd("edge-viewer")
        rgbd, cm1, cm2 = "glareguard/robot1/rgbd", "glareguard/robot1/costmap", "glareguard/robot2/costmap"
        bad2 = bad(d, "robot2")
        # Controls first: the same probes with the right credentials from the right place get the data.
        controls = probes(
            d,
            ("1 control: rgbd on robot1's loopback", r1.ns, listen(rgbd, reliability, "tcp/127.0.0.1:7447")),
            (
                "1 control: edge viewer on the edge's loopback",
                edge,
                listen(cm1, viewer, "tcp/127.0.0.1:7447"),
            ),
        )
        opened = ["open", "--timeout-s", "2", *ca]
        got = probes(
            d,
            # 1. robot1-reliability's password from the edge host
            ("1 rgbd via robot1's leaked port", edge, listen(rgbd, reliability, f"tcp/{r1.robot_addr}:{LEAK_PORT}")),
            ("1 at the edge's TLS port", r1.ns,
             [*opened, "--connect", edge_tls, "--user", reliability[0], f"--password={reliability[1]}"]),
            ("1 robot1's address, TLS", edge,
             [*opened, "--connect", f"tls/{r1.robot_addr}:7443", "--user", reliability[0], f"--password={reliability[1]}"]),
            # 1'. the edge viewer's password from a robot host
            ("1 edge viewer from robot1", r1.ns, listen(cm1, viewer, edge_tls, *ca)),
            # 2. robot1's own credentials against robot2
            ("2 robot1 reads robot2 at the edge", r1.ns, listen(cm2, robot1, edge_tls, *ca)),
            ("2 robot1 forges robot2 at the edge", r1.ns, forge(cm2, robot1, edge_tls, *ca)),
            ("2 robot2's router, TLS (from the edge host, which has a route to it)", edge,
             [*opened, "--connect", f"tls/{r2.robot_addr}:7443", "--user", robot1[0], f"--password={robot1[1]}"]),
            ("2 robot2's router from the edge (loopback port)", edge,
             [*opened, "--connect", f"tcp/{r2.robot_addr}:7447", "--user", robot1[0], f"--password={robot1[1]}"]),
        )  # fmt: skip
        REPORT["no_mtls"] = {k: received(v) for k, v in {**controls, **got}.items()}
        assert all(c["received"] >= N for c in controls.values()), controls
        leaked = got["1 rgbd via robot1's leaked port"]
        assert leaked["opened"] is True and leaked["received"] == 0, leaked  # let in, given nothing
        assert got["1 at the edge's TLS port"]["opened"] is False
        assert got["1 robot1's address, TLS"]["opened"] is False
        assert got["1 edge viewer from robot1"]["opened"] is True
        assert got["1 edge viewer from robot1"]["received"] == 0
        assert got["2 robot1 reads robot2 at the edge"]["opened"] is True
        assert got["2 robot1 reads robot2 at the edge"]["received"] == 0
        assert got["2 robot1 forges robot2 at the edge"]["published"] == 20
        assert got["2 robot2's router, TLS (from the edge host, which has a route to it)"]["opened"] is False
        assert got["2 robot2's router from the edge (loopback port)"]["opened"] is False
        # robot1's dictionary holds no password of the edge's (the edge dials nobody) nor of robot2's
        users = (d.plan.credentials_dir / "robot1-router.users").read_text().split()
        assert not any(u.startswith(("edge:", "robot2-")) for u in users)
        # Not one forged robot2 costmap reached the edge's subscriber, and real ones kept coming ...
        mark = d.edge_view("robot2")["seq"]["last_seq"]
        _wait(lambda: d.edge_view("robot2")["seq"]["last_seq"] >= mark + 5, 10.0, "robot2's costmaps", d)
        assert bad(d, "robot2") == bad2 == 0
        # ... while the same forgery with robot2's own credentials does arrive (control: the forged
        # payload does not decode, so the watcher counts it as a bad message)
        probes(
            d, ("2 control", r2.ns, forge(cm2, d.usrpwd("robot2-router"), f"tls/{r2.edge_addr}:7443", *ca))
        )
        REPORT["no_mtls"]["2 control: robot2's own credentials forge"] = (
            f"{delivered(d, 'robot2')} of 20 delivered"
        )
        assert_no_password_in_logs(d)
    print("\nleast-privilege report:\n" + json.dumps(REPORT, indent=1))


def test_under_mtls_every_subject_is_bound_to_its_certificate_name(tmp_path: Path) -> None:
    with fleet_deployment(tmp_path, mtls=True) as d:
        r1, r2 = d.r1, d.r2
        edge_tls, edge_tls2 = f"tls/{r1.edge_addr}:7443", f"tls/{r2.edge_addr}:7443"
        robot2 = d.usrpwd("robot2-router")
        cm2 = "glareguard/robot2/costmap"
        got = probes(
            d,
            (
                "3 robot2's password + robot1's certificate: forge",
                r1.ns,
                forge(cm2, robot2, edge_tls, *d.tls("robot1-router")),
            ),
            (
                "3 robot2's password + robot1's certificate: read",
                r1.ns,
                listen(cm2, robot2, edge_tls, *d.tls("robot1-router")),
            ),
            (
                "3 robot2's password + the edge's certificate: forge",
                r2.ns,
                forge(cm2, robot2, edge_tls2, *d.tls("edge")),
            ),
            (
                "3 robot2's password, no certificate",
                r2.ns,
                [
                    "open",
                    "--connect",
                    edge_tls2,
                    "--ca",
                    str(d.plan.tls_dir / "ca.pem"),
                    "--user",
                    robot2[0],
                    f"--password={robot2[1]}",
                ],
            ),
            (
                "3 edge viewer + robot1's certificate",
                r1.ns,
                listen(
                    "glareguard/robot1/costmap", d.usrpwd("edge-viewer"), edge_tls, *d.tls("robot1-router")
                ),
            ),
        )
        REPORT["mtls"] = {k: received(v) for k, v in got.items()}
        for label, result in got.items():
            if "no certificate" in label:
                assert result["opened"] is False, (label, result)
            else:
                assert result["opened"] is True, (label, result)  # the CA signed it: TLS lets it in ...
                assert result.get("received", 0) == 0, (label, result)  # ... the ACL names nobody
        mark = d.edge_view("robot2")["seq"]["last_seq"]
        _wait(lambda: d.edge_view("robot2")["seq"]["last_seq"] >= mark + 5, 10.0, "robot2's costmaps", d)
        assert bad(d, "robot2") == 0
        # control: robot2's password with robot2's own certificate does deliver
        probes(d, ("3 control", r2.ns, forge(cm2, robot2, edge_tls2, *d.tls("robot2-router"))))
        REPORT["mtls"]["3 control: robot2's own certificate forges"] = (
            f"{delivered(d, 'robot2')} of 20 delivered"
        )
        assert_no_password_in_logs(d)
    print("\nleast-privilege report:\n" + json.dumps(REPORT, indent=1))
