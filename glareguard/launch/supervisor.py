"""Start the services as separate processes on this host, watch them, stop them cleanly.

The supervisor process holds the Zenoh router (listening on ``router``, tcp/127.0.0.1:7447 by default,
so outside clients can connect); every service is a peer that connects to it and listens on a free
loopback port for direct links. Services run in their own process groups: Ctrl-C reaches only the
supervisor, which stops them in order (SIGTERM, then SIGKILL after ``grace_s``).

Start-up fails fast: every service's settings are validated here first (a bad value is one line naming
the service, the setting, the value and the flag or file it came from), then the consumers start and
the source only once every one of them said ``ok`` (so a replay loses no first frame). A service that
exits during start-up stops everything with its error line (``StartupError``). Services never outlive
the supervisor: the kernel sends them SIGTERM when it dies (Linux), and each also watches its parent.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, Literal

import yaml

from glareguard.bus.settings import BusSettings
from glareguard.errors import ConfigError, ServiceError
from glareguard.launch.registry import SERVICES, START_ORDER
from glareguard.launch.service import die_with_parent, load_service_settings
from glareguard.schemas import codec, keys
from glareguard.schemas.messages import Costmap, Heartbeat
from glareguard.settings import read_mapping

__all__ = ["START_ORDER", "StartupError", "Supervisor", "UpOptions", "default_config_dir"]
READY_STATES = ("ok", "fallback", "degraded")
OnExit = Literal["report", "restart", "stop"]


class StartupError(ServiceError):
    """A service exited, or never became ready, while the pipeline was starting."""


def default_config_dir() -> Path | None:
    """``deploy/`` of the source checkout, when there is one."""
    here = Path(__file__).resolve().parents[2] / "deploy"
    return here if here.is_dir() else None


RIG_PROFILE = "multicam.yaml"  # in the config folder: the settings `up --cameras N` (N >= 2) adds


def rig_overrides(path: Path | None) -> dict[str, list[str]]:
    """Per service, the ``key=value`` overrides of a rig profile (``deploy/multicam.yaml``): a mapping of
    service name to a nested mapping of its settings; no file, no overrides. A file that is not such a
    mapping, or names a service that does not exist, raises ``ConfigError``."""
    if path is None or not path.is_file():
        return {}
    data = read_mapping(path)
    out: dict[str, list[str]] = {}
    for service, tree in data.items():
        if service not in SERVICES:
            raise ConfigError(f"{path}: {service!r} is not a service ({', '.join(SERVICES)})")
        if not isinstance(tree, dict):
            raise ConfigError(f"{path}: {service} must map setting names to values")
        out[service] = [f"{key}={value}" for key, value in _flatten(tree)]
    return out


def _flatten(tree: Mapping[str, Any], prefix: str = "") -> list[tuple[str, str]]:
    items: list[tuple[str, str]] = []
    for key, value in tree.items():
        path = f"{prefix}{key}"
        if isinstance(value, dict):
            items += _flatten(value, path + ".")
        elif isinstance(value, str) and yaml.safe_load(value) == value:
            items.append((path, value))
        else:  # JSON is YAML flow style: apply_overrides parses it back to the same value
            items.append((path, json.dumps(value)))
    return items


@dataclass
class UpOptions:
    robot_id: str = "robot"
    router: str = "tcp/127.0.0.1:7447"
    monitor_host: str = "127.0.0.1"
    monitor_port: int = 8080
    scene: str = "corridor"
    glare: str = "L2"
    rate_hz: float = 30.0
    # simulated rig: the first N cameras of the standard rig (front, left, right, rear), each at rate_hz
    cameras: int = 1
    prerender_frames: int | None = None
    config_dir: Path | None = field(default_factory=default_config_dir)
    overrides: dict[str, list[str]] = field(default_factory=dict)
    services: tuple[str, ...] = START_ORDER
    log_dir: Path | None = None
    grace_s: float = 5.0
    # where an override came from, per service: key -> flag (e.g. {"source": {"rate_hz": "--rate"}})
    origins: dict[str, dict[str, str]] = field(default_factory=dict)
    startup_timeout_s: float = 90.0
    on_exit: OnExit = "restart"
    max_restarts: int = 3


@dataclass
class Child:
    name: str
    proc: subprocess.Popen[bytes]
    log_path: Path
    log_file: IO[bytes]
    started: float
    restarts: int = 0


class Supervisor:
    """``with Supervisor(opts) as sup:`` starts router + services; leaving the block stops everything."""

    def __init__(self, opts: UpOptions) -> None:
        self.opts = opts
        profile = opts.config_dir / RIG_PROFILE if opts.config_dir is not None and opts.cameras > 1 else None
        self._rig = rig_overrides(profile)
        self.children: dict[str, Child] = {}
        self.log_dir = opts.log_dir or Path(tempfile.mkdtemp(prefix="glareguard-up-"))
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.router: Any = None
        self._status: Any = None
        self._costmaps: Any = None
        self.heartbeats: dict[str, tuple[Heartbeat, float]] = {}
        self.last_costmap: Costmap | None = None
        self.exits: list[tuple[str, int]] = []
        self._reported: set[int] = set()
        self.costmaps_total = 0
        self.costmaps_ungated = 0
        self.costmaps_reused = 0  # gated by another frame's reliability map (fusion's overload rule)
        # (arrival, end-to-end ms, gated, reused map) of each costmap of the last 10 s
        self._recent: deque[tuple[float, float, bool, bool]] = deque()

    # ---- lifecycle -------------------------------------------------------------------------------
    def __enter__(self) -> Supervisor:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def config_file(self, name: str) -> Path | None:
        o = self.opts
        cfg = o.config_dir / SERVICES[name].config_file if o.config_dir is not None else None
        return cfg if cfg is not None and cfg.is_file() else None

    def preflight(self) -> None:
        """Validate every service's settings here, before anything starts (``ConfigError``, one line)."""
        for name in self.opts.services:
            load_service_settings(
                name, self.config_file(name), self.sets(name), self.opts.origins.get(name, {})
            )

    def start(self) -> None:
        from glareguard.bus.zenoh_transport import ZenohTransport

        self.preflight()
        self.router = ZenohTransport(BusSettings(mode="router", listen=[self.opts.router], connect=[]))
        rid = self.opts.robot_id
        self._status = self.router.subscribe(keys.status(rid), capacity=256)
        self._costmaps = self.router.subscribe(keys.costmap(rid), capacity=1024)
        try:
            consumers = [n for n in self.opts.services if n != "source"]
            for name in consumers:
                self.spawn(name)
            self.wait_ready(consumers)
            if "source" in self.opts.services:
                self.spawn("source")
                self.wait_ready(["source"])
        except BaseException:
            self.stop()
            raise

    def is_ready(self, name: str) -> bool:
        child = self.children.get(name)
        seen = self.heartbeats.get(name)
        return (
            child is not None
            and seen is not None
            and seen[0].pid == child.proc.pid
            and seen[0].state in READY_STATES
        )

    def wait_ready(self, names: list[str], timeout_s: float | None = None) -> None:
        """Until every service in ``names`` sent a ready heartbeat; ``StartupError`` when one exits
        first (with its error line) or the start-up timeout passes."""
        deadline = time.monotonic() + (self.opts.startup_timeout_s if timeout_s is None else timeout_s)
        waiting = list(names)
        while waiting:
            for name, code in self.poll():
                if code == 0 and name == "source":  # a short input may end before we look
                    waiting = [n for n in waiting if n != name]
                    continue
                if name in self.opts.services:
                    raise StartupError(
                        f"service {name} exited during start-up: {self.exit_reason(name, code)}"
                    )
            waiting = [n for n in waiting if not self.is_ready(n)]
            if not waiting:
                return
            if time.monotonic() > deadline:
                raise StartupError(
                    f"service {', '.join(waiting)} not ready after {self.opts.startup_timeout_s:.0f} s "
                    f"(logs in {self.log_dir})"
                )
            time.sleep(0.05)  # polling interval of a deadline loop

    def monitor_url(self) -> str:
        return f"http://{self.opts.monitor_host}:{self.opts.monitor_port}"

    def monitor_answers(self, timeout_s: float = 10.0) -> bool:
        """True once ``/health`` answers as this pipeline's monitor (its process, its robot)."""
        child = self.children.get("monitor")
        if child is None:
            return False
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if child.proc.poll() is not None:
                return False
            try:
                with urllib.request.urlopen(f"{self.monitor_url()}/health", timeout=1.0) as r:
                    body = json.loads(r.read())
            except urllib.error.HTTPError as exc:  # 503 while degraded is still an answer
                body = json.loads(exc.read() or b"{}")
            except (OSError, ValueError):
                time.sleep(0.1)  # polling interval of a deadline loop
                continue
            return bool(
                body.get("robot_id") == self.opts.robot_id and body.get("monitor_pid") == child.proc.pid
            )
        return False

    def sets(self, name: str) -> list[str]:
        """The overrides ``glareguard up`` gives service ``name``: its wiring, the flags, then --set."""
        o = self.opts
        sets = [
            f"robot_id={o.robot_id}",
            "bus.mode=peer",
            f"bus.connect=[{o.router}]",
            "bus.listen=[tcp/127.0.0.1:0]",
        ]
        if name == "monitor":
            sets += [f"host={o.monitor_host}", f"port={o.monitor_port}"]
        if name == "source":
            sets += [f"sim.scene={o.scene}", f"sim.glare={o.glare}", f"rate_hz={o.rate_hz}"]
            if o.prerender_frames is not None:
                sets.append(f"sim.prerender_frames={o.prerender_frames}")
            if o.cameras != 1:
                sets.append(f"sim.rig_cameras={o.cameras}")
        if name == "reliability" and o.cameras > 1:
            # one newest-wins buffer holds every camera's frames: one slot per camera, or one camera's
            # frame overwrites another's of the same instant
            sets.append(f"frame_buffer={o.cameras}")
        if o.cameras > 1:  # the rig profile's choices (why: its comments), before the user's --set
            sets += self._rig.get(name, [])
        sets += o.overrides.get(name, [])
        return sets

    def command(self, name: str) -> list[str]:
        cmd = [sys.executable, "-m", "glareguard", "service", name, "--parent-pid", str(os.getpid())]
        cfg = self.config_file(name)
        if cfg is not None:
            cmd += ["--config", str(cfg)]
        for item in self.sets(name):
            cmd += ["--set", item]
        origins = self.opts.origins.get(name)
        if origins:
            cmd += ["--origins", json.dumps(origins)]
        return cmd

    def spawn(self, name: str) -> Child:
        old = self.children.get(name)
        if old is not None and old.proc.poll() is None:
            raise ServiceError(f"service {name} is already running (pid {old.proc.pid})")
        log_path = self.log_dir / f"{name}.log"
        log_file = log_path.open("ab")
        env = dict(os.environ, OPENBLAS_NUM_THREADS="1", PYTHONUNBUFFERED="1")
        try:
            proc = subprocess.Popen(
                self.command(name),
                stdout=log_file,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                env=env,
                start_new_session=True,  # Ctrl-C goes to the supervisor only; it stops children in order
                preexec_fn=die_with_parent,  # and SIGKILL of the supervisor still stops them
            )
        except OSError as exc:
            log_file.close()
            raise ServiceError(f"cannot start service {name}: {exc}") from exc
        child = Child(name, proc, log_path, log_file, time.monotonic(), (old.restarts + 1) if old else 0)
        self.children[name] = child
        return child

    def kill(self, name: str, sig: int = signal.SIGKILL) -> None:
        child = self.children[name]
        if child.proc.poll() is None:
            child.proc.send_signal(sig)
            child.proc.wait(timeout=10)

    def stop(self) -> None:
        """SIGTERM every service (reverse start order), SIGKILL what is left after ``grace_s``."""
        for name in reversed(list(self.children)):
            proc = self.children[name].proc
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + self.opts.grace_s
        for child in self.children.values():
            remaining = max(0.0, deadline - time.monotonic())
            try:
                child.proc.wait(timeout=remaining)
            except subprocess.TimeoutExpired:
                child.proc.kill()
                child.proc.wait(timeout=5)
            child.log_file.close()
        if self.router is not None:
            self.router.close()
            self.router = None

    # ---- watching --------------------------------------------------------------------------------
    def poll(self) -> list[tuple[str, int]]:
        """Take in heartbeats and costmaps; the services that exited since the last poll (name, code)."""
        if self._status is not None:
            for sample in self._status.drain():
                try:
                    hb = codec.decode(sample.payload, Heartbeat)
                except Exception:  # a bad heartbeat is the monitor's business, not the status line's
                    continue
                self.heartbeats[hb.service] = (hb, time.monotonic())
        if self._costmaps is not None:
            for sample in self._costmaps.drain():
                try:
                    cm = codec.decode(sample.payload, Costmap)
                except Exception:
                    continue
                self.last_costmap = cm
                self.costmaps_total += 1
                self.costmaps_ungated += 0 if cm.gated else 1
                self.costmaps_reused += cm.reused_map
                e2e_ms = (sample.received_ns - cm.header.stamp_ns) / 1e6
                self._recent.append((time.monotonic(), e2e_ms, cm.gated, cm.reused_map))
        cutoff = time.monotonic() - 10.0
        while self._recent and self._recent[0][0] < cutoff:
            self._recent.popleft()
        exited = []
        for name, child in self.children.items():
            code = child.proc.poll()
            if code is not None and child.proc.pid not in self._reported:
                self._reported.add(child.proc.pid)
                exited.append((name, code))
                self.exits.append((name, code))
        return exited

    def drain_costmaps(self, quiet_s: float = 0.5, timeout_s: float = 5.0) -> None:
        """Take in costmaps until none came for ``quiet_s`` (the tail of a finished input)."""
        deadline = time.monotonic() + timeout_s
        last, seen = time.monotonic(), self.costmaps_total
        while time.monotonic() < deadline and time.monotonic() - last < quiet_s:
            self.poll()
            if self.costmaps_total != seen:
                last, seen = time.monotonic(), self.costmaps_total
            time.sleep(0.05)  # polling interval of a deadline loop

    def gated_share(self, window_s: float = 10.0) -> float | None:
        """Share of the costmaps of the last ``window_s`` fused with the reliability gate."""
        return self._recent_share(2, window_s)

    def reused_share(self, window_s: float = 10.0) -> float | None:
        """Share of the costmaps of the last ``window_s`` gated by another frame's reliability map."""
        return self._recent_share(3, window_s)

    def _recent_share(self, flag: int, window_s: float) -> float | None:
        cutoff = time.monotonic() - window_s
        recent = [entry[flag] for entry in self._recent if entry[0] >= cutoff]
        return None if not recent else sum(recent) / len(recent)

    def exit_reason(self, name: str, code: int) -> str:
        """Why a service exited, in words: its error line, or the signal that killed it."""
        if code < 0:
            try:
                sig = signal.Signals(-code).name
            except ValueError:
                sig = f"signal {-code}"
            return f"killed by {sig} (code {code})"
        line = self.error_line(name)
        return f"code {code}: {line}"

    def error_line(self, name: str) -> str:
        """The service's ``error: ...`` line (what the CLI prints for a glareguard error), else its
        last log line."""
        try:
            lines = self.children[name].log_path.read_text(errors="replace").strip().splitlines()
        except (OSError, KeyError):
            return ""
        for line in reversed(lines):
            if line.startswith("error: "):
                return line[len("error: ") :]
        return lines[-1] if lines else "(no output)"

    def status_line(self) -> str:
        now = time.monotonic()
        parts = []
        for name in self.opts.services:
            child = self.children.get(name)
            if child is not None and child.proc.poll() is not None:
                parts.append(f"{name}: EXITED({child.proc.returncode})")
                continue
            seen = self.heartbeats.get(name)
            if seen is None:
                parts.append(f"{name}: starting")
                continue
            hb, t = seen
            age = now - t
            state = hb.state if age < 3 * hb.period_s + 1.0 else "silent"
            extra = ""
            if name == "reliability":
                c = hb.counters
                extra = f" served {c.get('frames_served', 0)} skipped {c.get('frames_skipped', 0)}"
                if c.get("frames_covered"):  # frame_stride > 1: frames left to the covering map
                    extra += f" covered {c['frames_covered']}"
            if name == "fusion":
                extra = f" {hb.mode}"
            parts.append(f"{name}: {state}{extra}")
        rate = 0.0
        if len(self._recent) > 1:
            span = self._recent[-1][0] - self._recent[0][0]
            rate = (len(self._recent) - 1) / span if span > 0 else 0.0
        e2e = sorted(r[1] for r in self._recent)
        p50 = e2e[len(e2e) // 2] if e2e else float("nan")
        cm = self.last_costmap
        slow = "?" if cm is None else ("SLOW-DOWN" if (cm.degraded or cm.fallback) else "normal")
        gated = self.gated_share()
        reused = self.reused_share()
        gated_txt = "gated -" if gated is None else f"gated {100 * gated:5.1f} %"
        if reused:
            gated_txt += f" ({100 * reused:.1f} % by a reused map)"
        return " | ".join(parts) + f" | costmaps {rate:4.1f}/s {gated_txt} e2e p50 {p50:5.1f} ms | {slow}"
