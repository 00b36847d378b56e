"""The checked-in deployment files: example zenoh configs (no drift, zenoh loads them), systemd units
(restart policies, what they run, paths that exist), the Jetson and multi-camera profiles (load as
settings)."""

from __future__ import annotations

import configparser
import re
import shlex
from pathlib import Path

import pytest

from glareguard.deploy.examples import PLACEHOLDER, drift, example_configs
from glareguard.launch.service import SERVICES, load_service_settings

DEPLOY = Path(__file__).resolve().parents[3] / "deploy"
SYSTEMD = DEPLOY / "systemd"


def test_example_configs_match_the_generator() -> None:
    assert drift(DEPLOY / "zenoh") == [], "run: glareguard deploy examples"


@pytest.mark.parametrize("name", sorted(example_configs()))
def test_zenoh_accepts_every_example(name: str) -> None:
    import zenoh

    config = zenoh.Config.from_file(str(DEPLOY / "zenoh" / name))
    assert config.get_json("mode") in ('"router"', '"client"')
    text = (DEPLOY / "zenoh" / name).read_text()
    # No real secret is checked in: every password is the placeholder.
    for password in re.findall(r'"password": "([^"]*)"', text):
        assert password == PLACEHOLDER


def _unit(path: Path) -> configparser.ConfigParser:
    parser = configparser.ConfigParser(strict=False, interpolation=None)
    parser.optionxform = str  # type: ignore[assignment,method-assign]
    parser.read_string(path.read_text())
    return parser


UNITS = sorted(p.name for p in SYSTEMD.glob("*.service"))


def test_there_is_a_unit_per_service_and_router() -> None:
    assert set(UNITS) == {
        "glareguard-robot-router.service",
        "glareguard-edge-router.service",
        "glareguard-source.service",
        "glareguard-reliability.service",
        "glareguard-fusion.service",
        "glareguard-monitor.service",
        "glareguard-monitor@.service",
        "glareguard-compactor.service",
    }


@pytest.mark.parametrize("name", UNITS)
def test_units_restart_forever_and_run_glareguard(name: str) -> None:
    unit = _unit(SYSTEMD / name)
    service = unit["Service"]
    assert service["Restart"] == "always"
    assert 0 < float(service["RestartSec"]) <= 2
    assert unit["Unit"]["StartLimitIntervalSec"] == "0"  # never stop retrying
    assert service["User"] == "glareguard" and service["NoNewPrivileges"] == "yes"
    argv = shlex.split(service["ExecStart"].replace("\\\n", " "))
    assert argv[0] == "/opt/glareguard/.venv/bin/glareguard"
    if "router" in name:
        assert argv[1:3] == ["router", "--config"]
    elif "compactor" in name:
        assert argv[1:4] == ["deploy", "compact", "--config"]
        assert argv[4] == "${GLAREGUARD_ROOT}/zenoh/${GLAREGUARD_ROBOT_ID}-compactor.json5"
    else:
        assert argv[1] == "service" and argv[2] in SERVICES
        assert name.startswith(f"glareguard-{argv[2]}")
        # The settings file it names ships in deploy/, and the service joins as a client.
        settings = Path(argv[argv.index("--config") + 1].replace("/opt/glareguard/", f"{DEPLOY.parent}/"))
        assert settings.is_file()
        sets = [argv[i + 1] for i, a in enumerate(argv) if a == "--set"]
        assert "bus.mode=client" in sets and "bus.listen=[]" in sets
        assert any(s.startswith("bus.config_file=${GLAREGUARD_ROOT}/zenoh/") for s in sets)


def test_targets_pull_in_their_hosts_units() -> None:
    robot = _unit(SYSTEMD / "glareguard-robot.target")["Unit"]["Wants"].split()
    assert set(robot) == {
        "glareguard-robot-router.service",
        "glareguard-source.service",
        "glareguard-reliability.service",
        "glareguard-fusion.service",
    }
    # the edge: its router and the one monitor for every robot (the per-robot template is an option)
    assert _unit(SYSTEMD / "glareguard-edge.target")["Unit"]["Wants"].split() == [
        "glareguard-edge-router.service",
        "glareguard-monitor.service",
    ]


def _sets(unit_name: str) -> list[str]:
    argv = shlex.split(_unit(SYSTEMD / unit_name)["Service"]["ExecStart"].replace("\\\n", " "))
    return [argv[i + 1] for i, a in enumerate(argv) if a == "--set"]


def test_the_fleet_monitor_watches_every_robot_of_edge_monitor_env() -> None:
    from glareguard.deploy.edge_monitor import ENV_FILE

    unit = _unit(SYSTEMD / "glareguard-monitor.service")
    files = (SYSTEMD / "glareguard-monitor.service").read_text().splitlines()
    # the robot list is required (no '-'): a monitor that watches nobody must not start silently
    assert f"EnvironmentFile=/etc/glareguard/{ENV_FILE}" in files
    sets = _sets("glareguard-monitor.service")
    assert "robot_ids=${GLAREGUARD_ROBOT_IDS}" in sets and "port=${MONITOR_PORT}" in sets
    assert not any(s.startswith("robot_id=") for s in sets)
    assert "bus.config_file=${GLAREGUARD_ROOT}/zenoh/edge-monitor.json5" in sets
    assert unit["Install"]["WantedBy"] == "glareguard-edge.target"
    # the per-robot template stays available, one robot per instance
    template = _sets("glareguard-monitor@.service")
    assert (
        "robot_id=%i" in template
        and "bus.config_file=${GLAREGUARD_ROOT}/zenoh/edge-monitor.json5" in template
    )


def test_jetson_profile_asks_for_tensorrt_then_cuda_then_cpu() -> None:
    settings = load_service_settings("reliability", DEPLOY / "jetson" / "reliability.yaml", ["robot_id=r1"])
    assert settings.providers == [
        "TensorrtExecutionProvider",
        "CUDAExecutionProvider",
        "CPUExecutionProvider",
    ]
    dropin = _unit(DEPLOY / "jetson" / "glareguard-reliability.service.d" / "jetson.conf")["Service"]
    assert int(dropin["TimeoutStartSec"]) >= 300  # the first start builds the TensorRT engine
    text = (DEPLOY / "jetson" / "glareguard-reliability.service.d" / "jetson.conf").read_text()
    assert "Environment=ORT_TENSORRT_ENGINE_CACHE_ENABLE=1" in text
    assert "deploy/jetson/reliability.yaml" in text
    assert re.search(r"^ExecStart=$", text, re.MULTILINE)  # clears the base unit's ExecStart first


def test_multicam_profile_loads_over_each_services_file() -> None:
    from glareguard.launch.supervisor import rig_overrides

    sets = rig_overrides(DEPLOY / "multicam.yaml")
    assert set(sets) == {"reliability", "fusion"}
    rel = load_service_settings(
        "reliability", DEPLOY / SERVICES["reliability"].config_file, sets["reliability"]
    )
    fus = load_service_settings("fusion", DEPLOY / SERVICES["fusion"].config_file, sets["fusion"])
    assert rel.model == "drm_net_fast"
    assert fus.fusion.panes.enabled is False
    # what it changes is not what the one-camera files ship
    assert load_service_settings("fusion", DEPLOY / "fusion.yaml", []).fusion.panes.enabled is True
