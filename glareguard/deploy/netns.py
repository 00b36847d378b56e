"""Hosts on one machine: two Linux network namespaces joined by a veth pair (docs/design.md section 5).

``HostPair.create()`` makes ``<tag>-r`` (robot) and ``<tag>-e`` (edge) with a veth between them,
10.77.0.1/24 on the robot side and 10.77.0.2/24 on the edge side, loopback up in both. The addresses
live only inside these namespaces, so parallel runs with different tags never collide. ``close()``
kills every process started through the pair and deletes both namespaces (which deletes the veth);
use it as a context manager or in a fixture teardown.

Needs root (or CAP_SYS_ADMIN + CAP_NET_ADMIN) and the ``ip`` tool; ``namespace_support()`` says why
not when they are missing, so tests can skip with a clear reason.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
import signal
import subprocess
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Self

from glareguard.errors import ServiceError

ROBOT_ADDR = "10.77.0.1"
EDGE_ADDR = "10.77.0.2"
PREFIX_LEN = 24


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    try:
        return subprocess.run(["ip", *args], check=check, capture_output=True, text=True, timeout=10)
    except subprocess.CalledProcessError as exc:
        raise ServiceError(f"ip {' '.join(args)} failed: {exc.stderr.strip()}") from exc


def namespace_support() -> str | None:
    """None when namespaces and veths can be made here, else the reason they cannot."""
    if shutil.which("ip") is None:
        return "the 'ip' tool (iproute2) is not installed"
    if os.geteuid() != 0:
        return "making network namespaces needs root (CAP_SYS_ADMIN/CAP_NET_ADMIN)"
    tag = f"ggp{secrets.token_hex(3)}"
    try:
        made = subprocess.run(["ip", "netns", "add", tag], capture_output=True, text=True, timeout=10)
        if made.returncode != 0:
            return f"'ip netns add' failed: {made.stderr.strip()}"
        veth = subprocess.run(
            ["ip", "-n", tag, "link", "add", "ggprobe0", "type", "veth", "peer", "name", "ggprobe1"],
            capture_output=True,
            text=True,
            timeout=10,
        )
        if veth.returncode != 0:
            return f"cannot create a veth pair: {veth.stderr.strip()}"
        return None
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"cannot run 'ip': {exc}"
    finally:
        subprocess.run(["ip", "netns", "del", tag], capture_output=True, timeout=10, check=False)


@dataclass
class Proc:
    """A process started inside a namespace, with its log file."""

    name: str
    ns: str
    argv: list[str]
    popen: subprocess.Popen[bytes]
    log_path: Path

    def alive(self) -> bool:
        return self.popen.poll() is None

    def stop(self, timeout_s: float = 5.0, sig: int = signal.SIGTERM) -> int | None:
        """Signal the process (default SIGTERM) and wait; SIGKILL if it does not go in time."""
        if self.popen.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                self.popen.send_signal(sig)
            try:
                self.popen.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait(5.0)
        return self.popen.returncode

    def kill(self) -> int | None:
        """SIGKILL: what a crash looks like to the rest of the system."""
        return self.stop(timeout_s=5.0, sig=signal.SIGKILL)

    def log_tail(self, chars: int = 4000) -> str:
        try:
            return self.log_path.read_text(errors="replace")[-chars:]
        except OSError:
            return ""


@dataclass
class Hosts:
    """Namespaces made here, the processes started in them and their logs; ``close()`` removes all."""

    tag: str
    log_dir: Path
    procs: list[Proc] = field(default_factory=list)
    namespaces: list[str] = field(default_factory=list)
    _logs: list[IO[bytes]] = field(default_factory=list)

    def _add_namespace(self, ns: str) -> None:
        self.namespaces.append(ns)  # recorded first, so close() removes it even if 'add' half-failed
        _ip("netns", "add", ns)
        _ip("-n", ns, "link", "set", "lo", "up")

    def _link(self, ns_a: str, if_a: str, addr_a: str, ns_b: str, if_b: str, addr_b: str) -> None:
        # Make the veth inside ns_a, then move one end: nothing touches the host's own namespace, so a
        # crash mid-setup cannot leave an interface behind there.
        _ip("-n", ns_a, "link", "add", if_a, "type", "veth", "peer", "name", if_b)
        _ip("-n", ns_a, "link", "set", if_b, "netns", ns_b)
        for ns, ifname, addr in ((ns_a, if_a, addr_a), (ns_b, if_b, addr_b)):
            _ip("-n", ns, "addr", "add", f"{addr}/{PREFIX_LEN}", "dev", ifname)
            _ip("-n", ns, "link", "set", ifname, "up")

    def spawn(
        self,
        name: str,
        ns: str,
        argv: Sequence[str],
        env: Mapping[str, str] | None = None,
        cwd: Path | None = None,
    ) -> Proc:
        """Start ``argv`` inside namespace ``ns``; stdout+stderr go to ``<log_dir>/<name>.log``."""
        self.log_dir.mkdir(parents=True, exist_ok=True)
        log_path = self.log_dir / f"{name}.log"
        log = open(log_path, "ab")  # noqa: SIM115 - closed in close()
        self._logs.append(log)
        full_env = dict(os.environ)
        full_env.update(env or {})
        # 'ip netns exec' execs argv in place, so the Popen pid is the service itself.
        popen = subprocess.Popen(
            ["ip", "netns", "exec", ns, *argv], stdout=log, stderr=subprocess.STDOUT, env=full_env, cwd=cwd
        )
        proc = Proc(name=name, ns=ns, argv=list(argv), popen=popen, log_path=log_path)
        self.procs.append(proc)
        return proc

    def run(self, ns: str, argv: Sequence[str], timeout_s: float = 30.0) -> subprocess.CompletedProcess[str]:
        """Run ``argv`` in ``ns`` to completion (captured output)."""
        return subprocess.run(
            ["ip", "netns", "exec", ns, *argv], capture_output=True, text=True, timeout=timeout_s, check=False
        )

    def link_bytes(self, ns: str, ifname: str) -> dict[str, int]:
        """rx/tx byte counters of ``ifname`` in ``ns`` (what really crossed the link, TLS included)."""
        out = {}
        for direction in ("rx", "tx"):
            done = self.run(ns, ["cat", f"/sys/class/net/{ifname}/statistics/{direction}_bytes"], timeout_s=5)
            out[f"{direction}_bytes"] = int(done.stdout.strip() or 0)
        return out

    def close(self) -> None:
        """Kill every process started here, then delete the namespaces (and so the veths)."""
        for proc in reversed(self.procs):
            with contextlib.suppress(Exception):
                proc.stop(timeout_s=3.0)
        for log in self._logs:
            with contextlib.suppress(OSError):
                log.close()
        for ns in reversed(self.namespaces):
            _ip("netns", "del", ns, check=False)
        # Deleting a namespace is asynchronous for its interfaces; wait until it is gone from the list.
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline:
            listed = _ip("netns", "list", check=False).stdout.split()
            if not any(ns in listed for ns in self.namespaces):
                break
            time.sleep(0.05)

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _tag(tag: str | None) -> str:
    tag = tag or f"gg{secrets.token_hex(3)}"
    if len(tag) > 9:
        raise ServiceError(f"namespace tag {tag!r} is too long (interface names hold 15 chars)")
    return tag


@dataclass
class HostPair(Hosts):
    """A robot and an edge namespace joined by a veth; see the module docstring."""

    robot_ns: str = ""
    edge_ns: str = ""
    robot_if: str = ""
    edge_if: str = ""

    @classmethod
    def create(cls, log_dir: Path, tag: str | None = None) -> HostPair:
        tag = _tag(tag)
        pair = cls(tag=tag, log_dir=log_dir)
        pair.robot_ns, pair.edge_ns = f"{tag}-r", f"{tag}-e"
        pair.robot_if, pair.edge_if = f"{tag}r0", f"{tag}e0"
        try:
            pair._add_namespace(pair.robot_ns)
            pair._add_namespace(pair.edge_ns)
            pair._link(pair.robot_ns, pair.robot_if, ROBOT_ADDR, pair.edge_ns, pair.edge_if, EDGE_ADDR)
        except BaseException:
            pair.close()
            raise
        return pair

    def set_link(self, up: bool) -> None:
        """Take the veth down (both ends: no carrier, packets go nowhere) or bring it back up."""
        state = "up" if up else "down"
        _ip("-n", self.robot_ns, "link", "set", self.robot_if, state)
        _ip("-n", self.edge_ns, "link", "set", self.edge_if, state)


@dataclass(frozen=True)
class RobotLink:
    """Robot ``index``'s namespace and its veth to the edge (10.77.<index>.1 <-> 10.77.<index>.2)."""

    index: int
    ns: str
    robot_if: str
    edge_if: str
    robot_addr: str
    edge_addr: str


@dataclass
class Fleet(Hosts):
    """One edge namespace and ``n`` robot namespaces, each robot on its own veth (own /24) to the edge."""

    edge_ns: str = ""
    robots: list[RobotLink] = field(default_factory=list)

    @classmethod
    def create(cls, n: int, log_dir: Path, tag: str | None = None) -> Fleet:
        if not 1 <= n <= 200:
            raise ServiceError(f"a fleet has 1..200 robots, got {n}")
        tag = _tag(tag)
        fleet = cls(tag=tag, log_dir=log_dir)
        fleet.edge_ns = f"{tag}-e"
        try:
            fleet._add_namespace(fleet.edge_ns)
            for i in range(1, n + 1):
                link = RobotLink(
                    index=i,
                    ns=f"{tag}-r{i}",
                    robot_if=f"{tag}r{i}",
                    edge_if=f"{tag}e{i}",
                    robot_addr=f"10.77.{i}.1",
                    edge_addr=f"10.77.{i}.2",
                )
                fleet._add_namespace(link.ns)
                fleet._link(
                    link.ns, link.robot_if, link.robot_addr, fleet.edge_ns, link.edge_if, link.edge_addr
                )
                fleet.robots.append(link)
        except BaseException:
            fleet.close()
            raise
        return fleet
