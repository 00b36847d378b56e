"""Zenoh configurations of a robot + edge deployment, generated from one ``DeploymentPlan``.

Topology (docs/deploy.md has the diagram):

- every robot host runs a router. The robot's services join it as clients over loopback TCP
  (``tcp/127.0.0.1:7447``), each with its own user name. The robot router listens on loopback only and
  dials the edge over TLS (``tls/<edge address>:7443``) with its own user, password and (``mtls``)
  certificate.
- the edge host runs a router that listens for robots on TLS and for its own clients (monitor, viewers)
  on loopback; it dials nobody.

Why robots dial the edge: usrpwd authenticates only the side that opens a session, and the side that
accepts must hold the plain password to check it. An edge that dialled every robot would present one
password to all of them, so every robot would hold it and one stolen robot would open the others. A
robot that dials holds only its own password; the edge's dictionary holds one line per robot.

Security, on by default between hosts: TLS (``mtls`` adds client certificates), user/password on every
session, and ``access_control`` with ``default_permission: deny`` on both routers
(``glareguard.deploy.acl``). Every ACL subject is bound to where it may come from: a host's own services
and clients to the loopback interface (their passwords are useless from another host), a robot link to
its user name and, under mTLS, also to its certificate's name; the robot names the edge by the CN of the
server certificate it verified.

Measured here (eclipse-zenoh 1.10.2): a client without credentials, with a wrong password, or
speaking plain TCP to the TLS port is refused at session open; a put that the ACL denies is dropped by
the router; declarations must use exactly the rule's keys (a ``glareguard/r/**`` subscriber is not
covered by a rule on ``glareguard/r/costmap`` and is denied); a subject that lists usernames and
interfaces (or CNs) matches only a session that has both.
"""

from __future__ import annotations

import json
import os
import secrets
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from glareguard.deploy.acl import Subject, acl_config
from glareguard.errors import ConfigError
from glareguard.launch.registry import ROBOT_DEPLOYED
from glareguard.schemas.messages import ROBOT_ID_PATTERN

# every robot-host service of the registry with a zenoh user of its own
ROBOT_SERVICES: tuple[str, ...] = ROBOT_DEPLOYED
EDGE_CLIENTS = ("monitor", "viewer")
LOCAL_PORT = 7447
TLS_PORT = 7443
# The interface a host's own clients arrive on (they connect to 127.0.0.1); zenoh names it as the OS does.
LOOPBACK = "lo"
HOST_NAME = r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,62}$"


class RobotHost(BaseModel):
    """One robot host: its robot id (namespaces every key), its address, the edge address it dials."""

    model_config = ConfigDict(extra="forbid")

    robot_id: str = Field(pattern=ROBOT_ID_PATTERN)
    address: str = Field(min_length=1, description="IP or DNS name in the robot's TLS certificate")
    local_port: int = Field(default=LOCAL_PORT, ge=1, le=65535, description="loopback port of its router")
    edge_address: str | None = Field(
        default=None, description="address this robot dials the edge on (default: the edge's address)"
    )

    @property
    def host_name(self) -> str:
        """User and certificate CN of the robot's router (the edge's ACL names the robot link by them)."""
        return f"{self.robot_id}-router"


class EdgeHost(BaseModel):
    model_config = ConfigDict(extra="forbid")

    name: str = Field(default="edge", pattern=HOST_NAME)
    address: str = Field(default="127.0.0.1", description="address robots dial (in the edge's certificate)")
    local_port: int = Field(default=LOCAL_PORT, ge=1, le=65535)
    tls_port: int = Field(default=TLS_PORT, ge=1, le=65535, description="the TLS port robots dial")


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
    connect_retry_max_ms: int = Field(default=2000, ge=100, description="robots: max redial period")

    @field_validator("robots")
    @classmethod
    def _unique(cls, v: list[RobotHost]) -> list[RobotHost]:
        ids = [r.robot_id for r in v]
        if len(set(ids)) != len(ids):
            raise ValueError(f"robot ids must be unique, got {ids}")
        return v

    @model_validator(mode="after")
    def _distinct_names(self) -> DeploymentPlan:
        # Router user names are the robots' host names and the edge's: one may not take another's.
        taken = {r.host_name for r in self.robots} | {r.robot_id for r in self.robots} | set(EDGE_CLIENTS)
        if self.edge.name in taken:
            raise ValueError(f"edge name {self.edge.name!r} collides with a robot id, router or client user")
        return self

    def robot(self, robot_id: str) -> RobotHost:
        for r in self.robots:
            if r.robot_id == robot_id:
                return r
        raise ConfigError(
            f"robot {robot_id!r} is not in the plan (robots: {[r.robot_id for r in self.robots]})"
        )

    def edge_address_of(self, robot: RobotHost) -> str:
        return robot.edge_address or self.edge.address

    def edge_addresses(self) -> list[str]:
        """Every address the edge listens on for robots (the plan's, then the robots' own, once each)."""
        return list(dict.fromkeys([self.edge.address, *(self.edge_address_of(r) for r in self.robots)]))

    # File layout under root.
    @property
    def tls_dir(self) -> Path:
        return self.root / "tls"

    @property
    def ca_dir(self) -> Path:
        """The CA's key lives here, outside tls/ and outside every host bundle."""
        return self.root / "ca"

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


def robot_users(robot_id: str) -> list[str]:
    """Every user of a robot router's dictionary: its services and its local clients."""
    return [robot_user(robot_id, s) for s in (*ROBOT_SERVICES, *EDGE_CLIENTS)]


def _tls(plan: DeploymentPlan, host: str, listens: bool) -> dict[str, Any]:
    tls = plan.tls_dir
    out: dict[str, Any] = {
        "root_ca_certificate": str(tls / "ca.pem"),
        "enable_mtls": plan.mtls,
        "verify_name_on_connect": True,
    }
    if listens:
        out["listen_private_key"] = str(tls / f"{host}.key")
        out["listen_certificate"] = str(tls / f"{host}.pem")
    if plan.mtls and not listens:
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


def local_subject(id: str, role: str, robots: tuple[str, ...], user: str) -> Subject:
    """A subject for a host's own client: its user name, and only over loopback, so that its password
    opens nothing from another host (zenoh matches a subject only when the user and the interface do)."""
    return Subject(id=id, role=role, robots=robots, usernames=(user,), interfaces=(LOOPBACK,))


def robot_router_config(plan: DeploymentPlan, robot_id: str, password: str) -> dict[str, Any]:
    """The robot host's router: loopback TCP for its services; it dials the edge over TLS."""
    robot = plan.robot(robot_id)
    subjects = [local_subject(s, s, (robot_id,), robot_user(robot_id, s)) for s in ROBOT_SERVICES]
    # A monitor or viewer may also run on the robot itself (loopback), with its own users.
    subjects += [local_subject(f"local-{c}", c, (robot_id,), robot_user(robot_id, c)) for c in EDGE_CLIENTS]
    # The edge is the server of the robot's one TLS link: the robot verified its certificate against the
    # CA and the edge's address, and names it by that certificate (the edge sends no user to a robot).
    subjects.append(
        Subject(id="edge", role="edge_link", robots=(robot_id,), cert_common_names=(plan.edge.name,))
    )
    edge = f"tls/{_bind(plan.edge_address_of(robot))}:{plan.edge.tls_port}"
    return {
        "mode": "router",
        "listen": {"endpoints": [f"tcp/127.0.0.1:{robot.local_port}"]},
        "connect": {
            "endpoints": [edge],
            # The robot keeps redialling a lost edge forever, so a link that comes back heals unaided.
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
            "link": {"tls": _tls(plan, robot.host_name, listens=False), "tx": _tx(plan)},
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


def edge_router_config(plan: DeploymentPlan) -> dict[str, Any]:
    """The edge router: robots dial its TLS port, edge clients its loopback port; it dials nobody."""
    mtls = plan.mtls
    subjects = [
        Subject(
            id=f"robot-{r.robot_id}",
            role="robot_link",
            robots=(r.robot_id,),
            usernames=(r.host_name,),
            # Under mTLS the password must come with that robot's own certificate.
            cert_common_names=(r.host_name,) if mtls else (),
        )
        for r in plan.robots
    ]
    ids = tuple(r.robot_id for r in plan.robots)
    subjects += [local_subject(c, c, ids, c) for c in EDGE_CLIENTS]
    tls = [f"tls/{_bind(a)}:{plan.edge.tls_port}" for a in plan.edge_addresses()]
    return {
        "mode": "router",
        "listen": {"endpoints": [f"tcp/127.0.0.1:{plan.edge.local_port}", *tls]},
        "connect": {"endpoints": []},
        **_common(plan),
        "transport": {
            # Hosts share no memory. On one machine (namespaces) zenoh would otherwise move payloads
            # through /dev/shm and send only metadata over TLS, so the veth would not carry the data.
            "shared_memory": {"enabled": False},
            "link": {"tls": _tls(plan, plan.edge.name, listens=True), "tx": _tx(plan)},
            # The edge opens no session, so it needs no user of its own: only the dictionary.
            "auth": {"usrpwd": {"dictionary_file": str(plan.dictionary(plan.edge.name))}},
        },
        "access_control": acl_config(subjects),
    }


def edge_users(plan: DeploymentPlan) -> list[str]:
    """Every user of the edge router's dictionary: its clients, then one router user per robot."""
    return [*EDGE_CLIENTS, *(r.host_name for r in plan.robots)]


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


def _write_private(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        fh.write(text)
    os.chmod(path, 0o600)  # an existing file keeps its old mode through O_CREAT


def write_json5(path: Path, config: dict[str, Any], secret: bool) -> Path:
    """Write ``config`` as JSON (valid JSON5); configs holding a password get mode 0600."""
    text = json.dumps(config, indent=2) + "\n"
    if secret:
        _write_private(path, text)
    else:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    return path


def _password(plan: DeploymentPlan, user: str) -> str:
    """The user's password from ``credentials/<user>.password``, created (random) when missing."""
    path = plan.password_file(user)
    if path.exists():
        return path.read_text(encoding="utf-8").strip()
    value = secrets.token_urlsafe(24)
    while value.startswith("-"):  # a password that reads as an option breaks command lines that pass it
        value = secrets.token_urlsafe(24)
    _write_private(path, value + "\n")
    return value


def _write_dictionary(plan: DeploymentPlan, router: str, users: list[str]) -> Path:
    path = plan.dictionary(router)
    _write_private(path, "".join(f"{u}:{_password(plan, u)}\n" for u in users))
    return path


def host_users(plan: DeploymentPlan, host: str) -> list[str]:
    """The users whose passwords belong to ``host`` (a robot id or the edge's name): what rotating the
    host's credentials renews. A robot's include its router's own user (the edge checks it)."""
    if host == plan.edge.name:
        return list(EDGE_CLIENTS)
    robot = plan.robot(host)
    return [robot.host_name, *robot_users(robot.robot_id)]


def forget_passwords(plan: DeploymentPlan, host: str) -> list[str]:
    """Delete the password files of ``host``'s users, so the next ``render_all`` makes new ones."""
    users = host_users(plan, host)
    for user in users:
        plan.password_file(user).unlink(missing_ok=True)
    return users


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
        _write_dictionary(plan, robot.host_name, robot_users(rid))
        cfg = robot_router_config(plan, rid, _password(plan, robot.host_name))
        out[f"{rid}-router"] = write_json5(z / f"{rid}-router.json5", cfg, secret=True)
        local = f"tcp/127.0.0.1:{robot.local_port}"
        for s in (*ROBOT_SERVICES, *EDGE_CLIENTS):
            user = robot_user(rid, s)
            out[f"{rid}-{s}"] = write_json5(
                z / f"{rid}-{s}.json5", client_config(plan, user, _password(plan, user), local), secret=True
            )
    _write_dictionary(plan, plan.edge.name, edge_users(plan))
    # The edge router's config holds no password (its dictionary does), but it names its key files.
    out["edge-router"] = write_json5(z / "edge-router.json5", edge_router_config(plan), secret=True)
    edge_local = f"tcp/127.0.0.1:{plan.edge.local_port}"
    for c in EDGE_CLIENTS:
        out[f"edge-{c}"] = write_json5(
            z / f"edge-{c}.json5", client_config(plan, c, _password(plan, c), edge_local), secret=True
        )
    return out


def host_specs(plan: DeploymentPlan) -> list[tuple[str, tuple[str, ...]]]:
    """(certificate name, addresses) of every router in the plan, for ``glareguard.deploy.certs``."""
    specs: list[tuple[str, tuple[str, ...]]] = [(r.host_name, (r.address,)) for r in plan.robots]
    specs.append((plan.edge.name, tuple(plan.edge_addresses())))
    return specs


def host_bundle(plan: DeploymentPlan, host: str) -> list[Path]:
    """The files, relative to ``plan.root``, that ``host`` (a robot id or the edge's name) needs: its
    certificate and key, the CA certificate (never the CA key), its router's dictionary and configs."""
    if host == plan.edge.name:
        name, prefix = plan.edge.name, "edge"
        extra = [Path("edge-monitor.env")]
        configs = ["router", *EDGE_CLIENTS]
    else:
        robot = plan.robot(host)
        name, prefix, extra = robot.host_name, robot.robot_id, []
        configs = ["router", *ROBOT_SERVICES, *EDGE_CLIENTS]
    return [
        Path("tls/ca.pem"),
        Path(f"tls/{name}.pem"),
        Path(f"tls/{name}.key"),
        Path(f"credentials/{name}.users"),
        *(Path(f"zenoh/{prefix}-{c}.json5") for c in configs),
        *extra,
    ]
