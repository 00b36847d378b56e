"""The one edge monitor for the whole fleet: the environment file its systemd unit reads.

``glareguard deploy init`` writes ``<root>/edge-monitor.env`` naming every robot of the plan
(``GLAREGUARD_ROBOT_IDS=[robot1,robot2]``, the first is the monitor's default robot) and the HTTP
port; ``deploy/systemd/glareguard-monitor.service`` passes them as ``--set robot_ids=...`` and
``--set port=...``. Re-running ``deploy init`` with another robot list rewrites the file, so the
monitor follows the fleet. (The per-robot template ``glareguard-monitor@.service`` is the
alternative: one process per robot, each on its own port.)
"""

from __future__ import annotations

from pathlib import Path

from glareguard.deploy.zenoh_config import DeploymentPlan

ENV_FILE = "edge-monitor.env"
DEFAULT_PORT = 8080


def robot_ids_value(plan: DeploymentPlan) -> str:
    """Every robot id of the plan as a ``--set robot_ids=`` value: ``[robot1,robot2]``."""
    return "[" + ",".join(r.robot_id for r in plan.robots) + "]"


def monitor_env_text(plan: DeploymentPlan, port: int = DEFAULT_PORT) -> str:
    return (
        "# Written by `glareguard deploy init`: what the one edge monitor (glareguard-monitor.service)\n"
        "# watches. Every robot of the deployment; the first is the default robot of its endpoints.\n"
        f"GLAREGUARD_ROBOT_IDS={robot_ids_value(plan)}\n"
        "# Its HTTP port on the edge's loopback.\n"
        f"MONITOR_PORT={port}\n"
    )


def write_monitor_env(plan: DeploymentPlan, port: int = DEFAULT_PORT) -> Path:
    """Write ``<root>/edge-monitor.env`` (no secrets: mode 0644); its path."""
    path = plan.root / ENV_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(monitor_env_text(plan, port), encoding="utf-8")
    path.chmod(0o644)
    return path


def read_env(path: Path) -> dict[str, str]:
    """``KEY=value`` lines of a systemd environment file (comments and blank lines skipped)."""
    out = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        line = line.strip()
        if line and not line.startswith("#"):
            key, _, value = line.partition("=")
            out[key.strip()] = value.strip()
    return out
