"""Generated deployment configs: endpoints, TLS, auth, ACL subjects, secret file modes."""

from __future__ import annotations

import json
import stat
from pathlib import Path

import pytest

from glareguard.deploy.acl import allowed
from glareguard.deploy.zenoh_config import (
    DeploymentPlan,
    EdgeHost,
    RobotHost,
    edge_router_config,
    render_all,
    robot_router_config,
)
from glareguard.errors import ConfigError


def plan(tmp_path: Path, mtls: bool = False) -> DeploymentPlan:
    return DeploymentPlan(
        root=tmp_path,
        robots=[RobotHost(robot_id="r1", address="10.77.0.1"), RobotHost(robot_id="r2", address="10.77.1.1")],
        edge=EdgeHost(name="edge", address="10.77.0.2"),
        mtls=mtls,
    )


def test_robot_router_listens_tls_between_hosts_and_tcp_on_loopback(tmp_path: Path) -> None:
    cfg = robot_router_config(plan(tmp_path), "r1", "pw")
    assert cfg["mode"] == "router"
    assert cfg["listen"]["endpoints"] == ["tcp/127.0.0.1:7447", "tls/10.77.0.1:7443"]
    tls = cfg["transport"]["link"]["tls"]
    assert tls["root_ca_certificate"] == str(tmp_path / "tls/ca.pem")
    assert tls["listen_certificate"] == str(tmp_path / "tls/r1-router.pem")
    assert tls["enable_mtls"] is False and "connect_certificate" not in tls
    auth = cfg["transport"]["auth"]["usrpwd"]
    assert auth == {
        "user": "r1-router",
        "password": "pw",
        "dictionary_file": str(tmp_path / "credentials/r1-router.users"),
    }
    assert cfg["scouting"]["multicast"]["enabled"] is False
    acl = cfg["access_control"]
    assert allowed(acl, "r1-fusion", "ingress", "put", "glareguard/r1/costmap")
    assert not allowed(acl, "edge", "ingress", "put", "glareguard/r1/costmap")
    assert not allowed(acl, "r2-fusion", "ingress", "put", "glareguard/r1/costmap")


def test_mtls_adds_client_certs_and_cert_cn_subjects(tmp_path: Path) -> None:
    p = plan(tmp_path, mtls=True)
    cfg = robot_router_config(p, "r1", "pw")
    tls = cfg["transport"]["link"]["tls"]
    assert tls["enable_mtls"] is True
    assert tls["connect_certificate"] == str(tmp_path / "tls/r1-router.pem")
    edge = next(s for s in cfg["access_control"]["subjects"] if s["id"] == "edge")
    assert edge == {"id": "edge", "usernames": ["edge"], "cert_common_names": ["edge"]}


def test_edge_router_connects_to_every_robot_and_names_them_by_certificate(tmp_path: Path) -> None:
    cfg = edge_router_config(plan(tmp_path), "pw")
    connect = cfg["connect"]
    assert connect["endpoints"] == ["tls/10.77.0.1:7443", "tls/10.77.1.1:7443"]
    assert connect["exit_on_failure"] is False and connect["timeout_ms"] == -1
    assert cfg["listen"]["endpoints"] == ["tcp/127.0.0.1:7447"]
    subjects = {s["id"]: s for s in cfg["access_control"]["subjects"]}
    assert subjects["robot-r1"] == {"id": "robot-r1", "cert_common_names": ["r1-router"]}
    # The robot r1 link may deliver r1's costmap, never r2's; the monitor only reads.
    rules = cfg["access_control"]["rules"]
    put_r1 = next(r for r in rules if r["id"] == "robot-r1.ingress.put")
    assert "glareguard/r1/costmap" in put_r1["key_exprs"]
    assert not any(k.startswith("glareguard/r2/") for k in put_r1["key_exprs"])
    assert not allowed(cfg["access_control"], "monitor", "ingress", "put", "glareguard/r1/costmap")
    assert allowed(cfg["access_control"], "monitor", "egress", "put", "glareguard/r2/costmap")


def test_render_all_writes_configs_dictionaries_and_keeps_passwords(tmp_path: Path) -> None:
    p = plan(tmp_path)
    written = render_all(p)
    assert set(written) == {
        "r1-router", "r1-source", "r1-reliability", "r1-fusion", "r1-compactor", "r1-monitor", "r1-viewer",
        "r2-router", "r2-source", "r2-reliability", "r2-fusion", "r2-compactor", "r2-monitor", "r2-viewer",
        "edge-router", "edge-monitor", "edge-viewer",
    }  # fmt: skip
    for path in written.values():
        assert stat.S_IMODE(path.stat().st_mode) == 0o600  # they hold passwords
        json.loads(path.read_text())
    users = dict(
        line.split(":", 1) for line in (tmp_path / "credentials/r1-router.users").read_text().splitlines()
    )
    assert set(users) == {
        "r1-source", "r1-reliability", "r1-fusion", "r1-compactor", "r1-monitor", "r1-viewer", "edge",
    }  # fmt: skip
    fusion = json.loads(written["r1-fusion"].read_text())
    assert fusion["mode"] == "client"
    assert fusion["connect"]["endpoints"] == ["tcp/127.0.0.1:7447"]
    assert fusion["transport"]["auth"]["usrpwd"] == {"user": "r1-fusion", "password": users["r1-fusion"]}
    edge_users = (tmp_path / "credentials/edge.users").read_text().splitlines()
    assert [u.split(":")[0] for u in edge_users] == ["monitor", "viewer"]
    # The edge router logs in to the robot router with the password the robot's dictionary holds.
    edge = json.loads(written["edge-router"].read_text())
    assert edge["transport"]["auth"]["usrpwd"]["password"] == users["edge"]
    before = written["r1-fusion"].read_text()
    render_all(p)
    assert written["r1-fusion"].read_text() == before


def test_duplicate_robots_and_unknown_robot_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="unique"):
        DeploymentPlan(root=tmp_path, robots=[RobotHost(robot_id="a", address="x")] * 2)
    with pytest.raises(ConfigError, match="not in the plan"):
        plan(tmp_path).robot("r9")


def test_edge_link_never_blocks_the_robot_and_hosts_share_no_memory(tmp_path: Path) -> None:
    p = plan(tmp_path)
    robot = robot_router_config(p, "r1", "pw")
    (rule,) = robot["qos"]["network"]
    assert rule["flows"] == ["egress"] and rule["link_protocols"] == ["tls"] and rule["messages"] == ["put"]
    assert rule["overwrite"] == {"congestion_control": "drop"}
    cc = robot["transport"]["link"]["tx"]["queue"]["congestion_control"]
    assert cc == {"block": {"wait_before_close": 1_000_000}, "drop": {"wait_before_drop": 5000}}
    assert edge_router_config(p, "pw")["transport"]["shared_memory"] == {"enabled": False}
