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
    forget_passwords,
    host_specs,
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


def test_robot_router_listens_on_loopback_only_and_dials_the_edge(tmp_path: Path) -> None:
    cfg = robot_router_config(plan(tmp_path), "r1", "pw")
    assert cfg["mode"] == "router"
    assert cfg["listen"]["endpoints"] == ["tcp/127.0.0.1:7447"]
    connect = cfg["connect"]
    assert connect["endpoints"] == ["tls/10.77.0.2:7443"]
    assert connect["exit_on_failure"] is False and connect["timeout_ms"] == -1
    tls = cfg["transport"]["link"]["tls"]
    assert tls["root_ca_certificate"] == str(tmp_path / "tls/ca.pem")
    assert tls["verify_name_on_connect"] is True
    assert (
        tls["enable_mtls"] is False and "connect_certificate" not in tls and "listen_certificate" not in tls
    )
    auth = cfg["transport"]["auth"]["usrpwd"]
    assert auth == {
        "user": "r1-router",
        "password": "pw",
        "dictionary_file": str(tmp_path / "credentials/r1-router.users"),
    }
    assert cfg["scouting"]["multicast"]["enabled"] is False
    acl = cfg["access_control"]
    assert allowed(acl, "r1-fusion", "ingress", "put", "glareguard/r1/costmap")
    assert not allowed(acl, "edge", "ingress", "put", "glareguard/r1/costmap", cert_cn="edge")
    assert not allowed(acl, "r2-fusion", "ingress", "put", "glareguard/r1/costmap")


def test_robot_services_are_bound_to_loopback_and_the_edge_to_its_certificate(tmp_path: Path) -> None:
    acl = robot_router_config(plan(tmp_path), "r1", "pw")["access_control"]
    subjects = {s["id"]: s for s in acl["subjects"]}
    for sid in ("source", "reliability", "fusion", "compactor", "local-monitor", "local-viewer"):
        assert subjects[sid]["interfaces"] == ["lo"], subjects[sid]
    assert subjects["edge"] == {"id": "edge", "cert_common_names": ["edge"]}
    # the reliability service's password over the veth: no subject matches, the raw frames stay
    rgbd = "glareguard/r1/rgbd"
    assert allowed(acl, "r1-reliability", "ingress", "declare_subscriber", rgbd, interface="lo")
    assert not allowed(acl, "r1-reliability", "ingress", "declare_subscriber", rgbd, interface="veth0")
    assert not allowed(acl, "r1-reliability", "egress", "put", rgbd, interface="veth0")
    # the edge link reads costmaps, never frames
    assert allowed(acl, "", "egress", "put", "glareguard/r1/costmap", interface="veth0", cert_cn="edge")
    assert not allowed(acl, "", "egress", "put", rgbd, interface="veth0", cert_cn="edge")
    assert not allowed(
        acl, "", "egress", "put", "glareguard/r1/costmap", interface="veth0", cert_cn="r2-router"
    )


def test_mtls_adds_client_certs_and_binds_every_robot_link_to_its_certificate(tmp_path: Path) -> None:
    p = plan(tmp_path, mtls=True)
    tls = robot_router_config(p, "r1", "pw")["transport"]["link"]["tls"]
    assert tls["enable_mtls"] is True
    assert tls["connect_certificate"] == str(tmp_path / "tls/r1-router.pem")
    assert tls["connect_private_key"] == str(tmp_path / "tls/r1-router.key")
    edge = edge_router_config(p)
    assert edge["transport"]["link"]["tls"]["enable_mtls"] is True
    subjects = {s["id"]: s for s in edge["access_control"]["subjects"]}
    assert subjects["robot-r1"] == {
        "id": "robot-r1",
        "usernames": ["r1-router"],
        "cert_common_names": ["r1-router"],
    }
    acl = edge["access_control"]
    costmap = "glareguard/r2/costmap"
    assert allowed(acl, "r2-router", "ingress", "put", costmap, interface="veth0", cert_cn="r2-router")
    # r2's password with r1's certificate (or the edge's) is nobody: r2's costmaps cannot be forged so
    assert not allowed(acl, "r2-router", "ingress", "put", costmap, interface="veth0", cert_cn="r1-router")
    assert not allowed(acl, "r2-router", "ingress", "put", costmap, interface="veth0", cert_cn="edge")


def test_edge_router_listens_for_robots_and_names_each_by_its_own_user(tmp_path: Path) -> None:
    cfg = edge_router_config(plan(tmp_path))
    assert cfg["connect"]["endpoints"] == []
    assert cfg["listen"]["endpoints"] == ["tcp/127.0.0.1:7447", "tls/10.77.0.2:7443"]
    assert cfg["transport"]["auth"]["usrpwd"] == {"dictionary_file": str(tmp_path / "credentials/edge.users")}
    subjects = {s["id"]: s for s in cfg["access_control"]["subjects"]}
    assert subjects["robot-r1"] == {"id": "robot-r1", "usernames": ["r1-router"]}
    assert subjects["monitor"] == {"id": "monitor", "usernames": ["monitor"], "interfaces": ["lo"]}
    # The robot r1 link may deliver r1's costmap, never r2's, and reads nothing; the monitor only reads.
    acl = cfg["access_control"]
    rules = acl["rules"]
    put_r1 = next(r for r in rules if r["id"] == "robot-r1.ingress.put")
    assert "glareguard/r1/costmap" in put_r1["key_exprs"]
    assert not any(k.startswith("glareguard/r2/") for k in put_r1["key_exprs"])
    assert not allowed(acl, "r1-router", "ingress", "put", "glareguard/r2/costmap", interface="veth0")
    assert not allowed(acl, "r1-router", "egress", "put", "glareguard/r2/costmap", interface="veth0")
    assert not allowed(acl, "r1-router", "egress", "put", "glareguard/r1/costmap", interface="veth0")
    assert not allowed(acl, "monitor", "ingress", "put", "glareguard/r1/costmap")
    assert allowed(acl, "monitor", "egress", "put", "glareguard/r2/costmap")
    # the viewer's password from a robot host: nobody
    assert not allowed(acl, "viewer", "egress", "put", "glareguard/r2/costmap", interface="veth0")


def test_each_robot_dials_its_own_edge_address_and_the_ports_are_options(tmp_path: Path) -> None:
    p = DeploymentPlan(
        root=tmp_path,
        robots=[
            RobotHost(robot_id="r1", address="10.77.1.1", edge_address="10.77.1.2"),
            RobotHost(robot_id="r2", address="10.77.2.1", edge_address="10.77.2.2", local_port=7448),
        ],
        edge=EdgeHost(name="edge", address="10.77.1.2", tls_port=7444, local_port=7449),
    )
    assert robot_router_config(p, "r2", "pw")["connect"]["endpoints"] == ["tls/10.77.2.2:7444"]
    assert robot_router_config(p, "r2", "pw")["listen"]["endpoints"] == ["tcp/127.0.0.1:7448"]
    assert edge_router_config(p)["listen"]["endpoints"] == [
        "tcp/127.0.0.1:7449", "tls/10.77.1.2:7444", "tls/10.77.2.2:7444",
    ]  # fmt: skip
    assert host_specs(p)[-1] == ("edge", ("10.77.1.2", "10.77.2.2"))
    written = render_all(p)
    fusion = json.loads(written["r2-fusion"].read_text())
    assert fusion["connect"]["endpoints"] == ["tcp/127.0.0.1:7448"]
    viewer = json.loads(written["edge-viewer"].read_text())
    assert viewer["connect"]["endpoints"] == ["tcp/127.0.0.1:7449"]


def _users(path: Path) -> dict[str, str]:
    return dict(line.split(":", 1) for line in path.read_text().splitlines())


def test_render_all_writes_configs_dictionaries_and_keeps_passwords(tmp_path: Path) -> None:
    p = plan(tmp_path)
    written = render_all(p)
    assert set(written) == {
        "r1-router", "r1-source", "r1-reliability", "r1-fusion", "r1-compactor", "r1-monitor", "r1-viewer",
        "r2-router", "r2-source", "r2-reliability", "r2-fusion", "r2-compactor", "r2-monitor", "r2-viewer",
        "edge-router", "edge-monitor", "edge-viewer",
    }  # fmt: skip
    for path in written.values():
        assert stat.S_IMODE(path.stat().st_mode) == 0o600  # they hold passwords or name keys
        json.loads(path.read_text())
    users = _users(tmp_path / "credentials/r1-router.users")
    assert set(users) == {
        "r1-source", "r1-reliability", "r1-fusion", "r1-compactor", "r1-monitor", "r1-viewer",
    }  # fmt: skip
    fusion = json.loads(written["r1-fusion"].read_text())
    assert fusion["mode"] == "client"
    assert fusion["connect"]["endpoints"] == ["tcp/127.0.0.1:7447"]
    assert fusion["transport"]["auth"]["usrpwd"] == {"user": "r1-fusion", "password": users["r1-fusion"]}
    edge_users = _users(tmp_path / "credentials/edge.users")
    assert list(edge_users) == ["monitor", "viewer", "r1-router", "r2-router"]
    # Each robot router logs in to the edge with its own password, the one the edge's dictionary holds.
    for rid in ("r1", "r2"):
        robot = json.loads(written[f"{rid}-router"].read_text())
        assert robot["transport"]["auth"]["usrpwd"]["password"] == edge_users[f"{rid}-router"]
    assert edge_users["r1-router"] != edge_users["r2-router"]
    before = written["r1-fusion"].read_text()
    render_all(p)
    assert written["r1-fusion"].read_text() == before


def test_no_password_a_robot_holds_opens_another_host(tmp_path: Path) -> None:
    """What a stolen robot r1 gives away (every password in its router's dictionary and configs) is
    accepted nowhere but on r1, and on the edge only as r1's own link."""
    p = plan(tmp_path)
    written = render_all(p)
    held = set(_users(tmp_path / "credentials/r1-router.users").items())
    for name, path in written.items():
        if name.startswith("r1-"):
            usrpwd = json.loads(path.read_text())["transport"]["auth"]["usrpwd"]
            held.add((usrpwd["user"], usrpwd["password"]))
    r2 = set(_users(tmp_path / "credentials/r2-router.users").items())
    edge = set(_users(tmp_path / "credentials/edge.users").items())
    assert held & r2 == set()
    assert {u for u, _ in held & edge} == {"r1-router"}
    passwords = {pw for _, pw in held}
    assert passwords.isdisjoint(pw for _, pw in r2)


def test_rotating_one_host_changes_its_passwords_only(tmp_path: Path) -> None:
    p = plan(tmp_path)
    render_all(p)
    snapshot = {f.name: f.read_text() for f in (tmp_path / "credentials").iterdir()}
    assert forget_passwords(p, "r1")[0] == "r1-router"
    render_all(p)
    after = {f.name: f.read_text() for f in (tmp_path / "credentials").iterdir()}
    changed = {n for n in after if after[n] != snapshot.get(n)}
    assert changed == {
        "r1-router.password", "r1-router.users", "edge.users", *(f"r1-{s}.password" for s in
        ("source", "reliability", "fusion", "compactor", "monitor", "viewer")),
    }  # fmt: skip
    assert (
        _users(tmp_path / "credentials/edge.users")["r2-router"]
        == _users_text(snapshot["edge.users"])["r2-router"]
    )


def _users_text(text: str) -> dict[str, str]:
    return dict(line.split(":", 1) for line in text.splitlines())


def test_duplicate_robots_and_unknown_robot_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="unique"):
        DeploymentPlan(root=tmp_path, robots=[RobotHost(robot_id="a", address="x")] * 2)
    with pytest.raises(ValueError, match="collides"):
        DeploymentPlan(
            root=tmp_path, robots=[RobotHost(robot_id="a", address="x")], edge=EdgeHost(name="a-router")
        )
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
    assert edge_router_config(p)["transport"]["shared_memory"] == {"enabled": False}


def test_a_generated_password_never_begins_with_a_dash(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """token_urlsafe starts with "-" once in 64; such a password passed as its own argument reads as an
    option (a fresh-clone run failed on exactly that), so the generator draws again."""
    import glareguard.deploy.zenoh_config as zc

    draws = iter(["-looks-like-an-option", "--also", "plain-one"])
    monkeypatch.setattr(zc.secrets, "token_urlsafe", lambda n: next(draws))
    assert zc._password(plan(tmp_path), "r1-fusion") == "plain-one"
