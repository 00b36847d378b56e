"""Zenoh configurations of a robot + edge deployment, generated from one ``DeploymentPlan``.

Topology (docs/deploy.md has the diagram):

- every robot host runs a router. The robot's services join it as clients over loopback TCP
  (``tcp/127.0.0.1:7447``), each with its own user name; the router listens for other hosts on TLS
  only (``tls/<address>:7443``).
- the edge host runs a router that connects to every robot router over TLS (rustls verifies the robot's
  certificate against the CA and its address); edge clients (monitor, viewers) join it over loopback.

Security, on by default between hosts: TLS (``mtls`` adds client certificates), user/password on every
link (each router holds a dictionary of the users that may open a session to it), and
``access_control`` with ``default_permission: deny`` on both routers (``glareguard.deploy.acl``). The
edge cannot learn a robot router's user name (usrpwd authenticates the side that connects), but it
sees the robot's TLS server certificate, so the edge's ACL names robot links by certificate CN.

Measured here (eclipse-zenoh 1.10.2): a client without credentials, with a wrong password, or
speaking plain TCP to the TLS port is refused at session open; a put that the ACL denies is dropped by
the router; declarations must use exactly the rule's keys (a ``glareguard/r/**`` subscriber is not
covered by a rule on ``glareguard/r/costmap`` and is denied).
"""

from __future__ import annotations

import json
import secrets
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from glareguard.deploy.acl import Subject, acl_config
from glareguard.errors import ConfigError
from glareguard.launch.registry import ROBOT_DEPLOYED
from glareguard.schemas.messages import ROBOT_ID_PATTERN

# every robot-host service of the registry with a zenoh user of its own
ROBOT_SERVICES: tuple[str, ...] = ROBOT_DEPLOYED
EDGE_CLIENTS = ("monitor", "viewer")
LOCAL_PORT = 7447
TLS_PORT = 7443


class RobotHost(BaseModel):
    """One robot host: its robot id (namespaces every key), the address the edge reaches it on."""

    model_config = ConfigDict(extra="forbid")

    robot_id: str = Field(pattern=ROBOT_ID_PATTERN)
    address: str = Field(min_length=1, description="IP or DNS name in the robot's TLS certificate")
    tls_port: int = Field(default=TLS_PORT, ge=1, le=65535)
    local_port: int = Field(default=LOCAL_PORT, ge=1, le=65535)

    @property
    def host_name(self) -> str:
        """Certificate CN of the robot's router (the edge's ACL names the robot link by it)."""
        return f"{self.robot_id}-router"


class EdgeHost(BaseModel):
    model_config = ConfigDict(extra="forbid")

    name: str = Field(default="edge", pattern=r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,62}$")
    address: str = Field(default="127.0.0.1", description="address in the edge's certificate (mTLS)")
    local_port: int = Field(default=LOCAL_PORT, ge=1, le=65535)


class DeploymentPlan(BaseModel):
    """Everything the generated configs depend on; ``root`` is where certs/credentials live."""

    model_config = ConfigDict(extra="forbid")

    root: Path = Field(default=Path("/etc/glareguard"), description="holds tls/, credentials/, zenoh/")
    robots: list[RobotHost] = Field(min_length=1)
    edge: EdgeHost = Field(default_factory=EdgeHost)
    mtls: bool = Field(default=False, description="require client certificates on TLS links too")
    lease_ms: int = Field(
        default=4000,
        ge=500,
        description="zenoh lease: a silent link is closed (tokens dropped) after this long",
    )
    block_wait_before_close_us: int = Field(
        default=1_000_000,
        ge=10_000,
        description="a link whose queue stays full this long under BLOCK is closed, so a dead edge "
        "link cannot stall the robot's own pipeline for longer",
    )
    drop_wait_us: int = Field(default=5000, ge=0, description="DROP puts wait this long for queue space")
    connect_retry_max_ms: int = Field(default=2000, ge=100, description="edge: max reconnect period")

    @field_validator("robots")
    @classmethod
    def _unique(cls, v: list[RobotHost]) -> list[RobotHost]:
        ids = [r.robot_id for r in v]
        if len(set(ids)) != len(ids):
            raise ValueError(f"robot ids must be unique, got {ids}")
        return v

    def robot(self, robot_id: str) -> RobotHost:
        for r in self.robots:
            if r.robot_id == robot_id:
                return r
        raise ConfigError(
            f"robot {robot_id!r} is not in the plan (robots: {[r.robot_id for r in self.robots]})"
        )

    # File layout under root.
    @property
    def tls_dir(self) -> Path:
        return self.root / "tls"

    @property
    def credentials_dir(self) -> Path:
        return self.root / "credentials"

    @property
    def zenoh_dir(self) -> Path:
        return self.root / "zenoh"

    def dictionary(self, router: str) -> Path:
        """The user:password dictionary a router checks incoming sessions against."""
        return self.credentials_dir / f"{router}.users"

    def password_file(self, user: str) -> Path:
        return self.credentials_dir / f"{user}.password"


def robot_user(robot_id: str, service: str) -> str:
    """User name of a robot service (unique across the fleet, so one dictionary could serve all)."""
    return f"{robot_id}-{service}"


def _tls(plan: DeploymentPlan, host: str) -> dict[str, Any]:
    tls = plan.tls_dir
    out: dict[str, Any] = {
        "root_ca_certificate": str(tls / "ca.pem"),
        "listen_private_key": str(tls / f"{host}.key"),
        "listen_certificate": str(tls / f"{host}.pem"),
        "enable_mtls": plan.mtls,
        "verify_name_on_connect": True,
    }
    if plan.mtls:
        out["connect_private_key"] = str(tls / f"{host}.key")
        out["connect_certificate"] = str(tls / f"{host}.pem")
    return out


def _common(plan: DeploymentPlan) -> dict[str, Any]:
    return {
        # Explicit endpoints only: scouting would let peers find each other and bypass router ACLs.
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
        "timestamping": {"enabled": {"router": True, "peer": True, "client": False}},
    }


def _tx(plan: DeploymentPlan) -> dict[str, Any]:
    return {
        "lease": plan.lease_ms,
        "keep_alive": 4,
        "queue": {
            "congestion_control": {
                "block": {"wait_before_close": plan.block_wait_before_close_us},
                # A DROP message waits this long for queue space before it is dropped: rides out a
                # momentary burst on a healthy link, costs at most this per message on a dead one.
                "drop": {"wait_before_drop": plan.drop_wait_us},
            }
        },
    }


def robot_router_config(plan: DeploymentPlan, robot_id: str, password: str) -> dict[str, Any]:
    """The robot host's router: loopback TCP for its services, TLS for other hosts."""
    robot = plan.robot(robot_id)
    subjects = [
        Subject(id=s, role=s, robots=(robot_id,), usernames=(robot_user(robot_id, s),))
        for s in ROBOT_SERVICES
    ]
    # A monitor or viewer may also run on the robot itself (loopback), with its own users.
    subjects += [
        Subject(id=f"local-{c}", role=c, robots=(robot_id,), usernames=(robot_user(robot_id, c),))
        for c in EDGE_CLIENTS
    ]
    edge_cn = (plan.edge.name,) if plan.mtls else ()
    subjects.append(
        Subject(
            id="edge",
            role="edge_link",
            robots=(robot_id,),
            usernames=(plan.edge.name,),
            cert_common_names=edge_cn,
        )
    )
    return {
        "mode": "router",
        "listen": {
            "endpoints": [
                f"tcp/127.0.0.1:{robot.local_port}",
                f"tls/{_bind(robot.address)}:{robot.tls_port}",
            ]
        },
        "connect": {"endpoints": []},
        **_common(plan),
        "transport": {
            "link": {"tls": _tls(plan, robot.host_name), "tx": _tx(plan)},
            "auth": {
                "usrpwd": {
                    "user": robot.host_name,
                    "password": password,
                    "dictionary_file": str(plan.dictionary(robot.host_name)),
                }
            },
        },
        # What leaves the robot over TLS (to the edge) is sent with congestion control DROP whatever the
        # publisher asked for: the services publish with BLOCK, and a dead or slow edge link must never
        # stall the robot's own pipeline. A dropped costmap shows as a sequence gap at the edge.
        "qos": {
            "network": [
                {
                    "id": "edge-link-never-blocks",
                    "messages": ["put"],
                    "flows": ["egress"],
                    "link_protocols": ["tls"],
                    "overwrite": {"congestion_control": "drop"},
                }
            ]
        },
        "access_control": acl_config(subjects),
    }


def _bind(address: str) -> str:
    return f"[{address}]" if ":" in address else address


def edge_router_config(plan: DeploymentPlan, password: str) -> dict[str, Any]:
    """The edge router: connects to every robot router over TLS, serves edge clients on loopback."""
    subjects = [
        Subject(
            id=f"robot-{r.robot_id}",
            role="robot_link",
            robots=(r.robot_id,),
            cert_common_names=(r.host_name,),
        )
        for r in plan.robots
    ]
    ids = tuple(r.robot_id for r in plan.robots)
    subjects += [Subject(id=c, role=c, robots=ids, usernames=(c,)) for c in EDGE_CLIENTS]
    return {
        "mode": "router",
        "listen": {"endpoints": [f"tcp/127.0.0.1:{plan.edge.local_port}"]},
        "connect": {
            "endpoints": [f"tls/{_bind(r.address)}:{r.tls_port}" for r in plan.robots],
            # Routers keep retrying a lost robot forever, so a link that comes back heals unaided.
            "timeout_ms": -1,
            "exit_on_failure": False,
            "retry": {
                "period_init_ms": 250,
                "period_max_ms": plan.connect_retry_max_ms,
                "period_increase_factor": 2,
            },
        },
        **_common(plan),
        "transport": {
            # Hosts share no memory. On one machine (namespaces) zenoh would otherwise move payloads
            # through /dev/shm and send only metadata over TLS, so the veth would not carry the data.
            "shared_memory": {"enabled": False},
            "link": {"tls": _tls(plan, plan.edge.name), "tx": _tx(plan)},
            "auth": {
                "usrpwd": {
                    "user": plan.edge.name,
                    "password": password,
                    "dictionary_file": str(plan.dictionary(plan.edge.name)),
                }
            },
        },
        "access_control": acl_config(subjects),
    }


def client_config(plan: DeploymentPlan, user: str, password: str, router: str) -> dict[str, Any]:
    """A service's client config: one loopback router endpoint, its user name and password.

    Clients keep retrying their router (``exit_on_failure`` false, ``timeout_ms`` -1), so a service
    survives a router restart without being restarted itself.
    """
    return {
        "mode": "client",
        "connect": {
            "endpoints": [router],
            "timeout_ms": -1,
            "exit_on_failure": False,
            "retry": {"period_init_ms": 100, "period_max_ms": 1000, "period_increase_factor": 2},
        },
        **_common(plan),
        "transport": {"auth": {"usrpwd": {"user": user, "password": password}}},
    }


HostRole = Literal["robot", "edge"]


def write_json5(path: Path, config: dict[str, Any], secret: bool) -> Path:
    """Write ``config`` as JSON (valid JSON5); configs holding a password get mode 0600."""
    import os

    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600 if secret else 0o644)
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        json.dump(config, fh, indent=2)
        fh.write("\n")
    return path


def _password(plan: DeploymentPlan, user: str) -> str:
    """The user's password from ``credentials/<user>.password``, created (random) when missing."""
    import os

    path = plan.password_file(user)
    if path.exists():
        return path.read_text(encoding="utf-8").strip()
    path.parent.mkdir(parents=True, exist_ok=True)
    value = secrets.token_urlsafe(24)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        fh.write(value + "\n")
    return value


def _write_dictionary(plan: DeploymentPlan, router: str, users: list[str]) -> Path:
    import os

    path = plan.dictionary(router)
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = "".join(f"{u}:{_password(plan, u)}\n" for u in users)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        fh.write(lines)
    return path


def render_all(plan: DeploymentPlan) -> dict[str, Path]:
    """Write credentials and every zenoh config of ``plan`` under ``plan.root``; name -> path.

    Names: ``<robot>-router``, ``<robot>-<service>`` (client configs), ``edge-router``,
    ``edge-<client>``. Existing passwords are kept, so re-rendering does not lock hosts out.
    Certificates are made separately (``glareguard certs``).
    """
    out: dict[str, Path] = {}
    z = plan.zenoh_dir
    for robot in plan.robots:
        rid = robot.robot_id
        users = [robot_user(rid, s) for s in (*ROBOT_SERVICES, *EDGE_CLIENTS)] + [plan.edge.name]
        _write_dictionary(plan, robot.host_name, users)
        cfg = robot_router_config(plan, rid, _password(plan, robot.host_name))
        out[f"{rid}-router"] = write_json5(z / f"{rid}-router.json5", cfg, secret=True)
        local = f"tcp/127.0.0.1:{robot.local_port}"
        for s in (*ROBOT_SERVICES, *EDGE_CLIENTS):
            user = robot_user(rid, s)
            out[f"{rid}-{s}"] = write_json5(
                z / f"{rid}-{s}.json5", client_config(plan, user, _password(plan, user), local), secret=True
            )
    _write_dictionary(plan, plan.edge.name, list(EDGE_CLIENTS))
    out["edge-router"] = write_json5(
        z / "edge-router.json5", edge_router_config(plan, _password(plan, plan.edge.name)), secret=True
    )
    edge_local = f"tcp/127.0.0.1:{plan.edge.local_port}"
    for c in EDGE_CLIENTS:
        out[f"edge-{c}"] = write_json5(
            z / f"edge-{c}.json5", client_config(plan, c, _password(plan, c), edge_local), secret=True
        )
    return out


def host_specs(plan: DeploymentPlan) -> list[tuple[str, tuple[str, ...]]]:
    """(certificate name, addresses) of every router in the plan, for ``glareguard.deploy.certs``."""
    specs: list[tuple[str, tuple[str, ...]]] = [(r.host_name, (r.address,)) for r in plan.robots]
    specs.append((plan.edge.name, (plan.edge.address,)))
    return specs
