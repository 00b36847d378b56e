"""Every service of glareguard, declared once: its settings model, how it is built, its start order,
the host it runs on, its settings file in ``deploy/``, and which errors of its start-up name which
setting. Every other list of service names (the CLI, ``glareguard up``, the supervisor) derives from
``SERVICES``.

Models and builders are named as ``module:attribute`` and imported only when used, so listing the
services (``glareguard --help``, ``--set`` parsing) does not import numba, onnxruntime or uvicorn.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from typing import Any, Literal

from pydantic import BaseModel

from glareguard.errors import ConfigError, ModelError, RecordingError

Host = Literal["robot", "edge"]


@dataclass(frozen=True)
class ServiceSpec:
    """One service. ``build`` is ``f(settings, transport) -> node`` where the node has ``run(stop)``
    (its return value, if any, is logged as the service's summary) and optionally ``close()``.

    ``errors`` maps an exception type raised while building to the setting that caused it, so a
    start-up failure names the setting, its value and where it came from.
    """

    name: str
    settings: str
    build: str
    order: int
    host: Host = "robot"
    errors: dict[type[BaseException], str] = field(default_factory=dict)
    # started by `glareguard up` only when asked for (the compactor, the ROS relay / Foxglove view)
    optional: bool = False
    # a robot or edge deployment gives it its own zenoh user and ACL role (``glareguard deploy init``)
    deployed: bool = True

    @property
    def config_file(self) -> str:
        return f"{self.name}.yaml"

    def settings_model(self) -> type[BaseModel]:
        model: type[BaseModel] = _resolve(self.settings)
        return model

    def builder(self) -> Any:
        return _resolve(self.build)


def _resolve(target: str) -> Any:
    module, _, attr = target.partition(":")
    return getattr(importlib.import_module(module), attr)


SPECS: tuple[ServiceSpec, ...] = (
    ServiceSpec(
        "monitor",
        "glareguard.services.monitor.settings:MonitorSettings",
        "glareguard.services.monitor.runtime:build",
        order=0,
        host="edge",
        errors={OSError: "port"},
    ),
    ServiceSpec(
        "fusion",
        "glareguard.services.fusion.node_settings:FusionServiceSettings",
        "glareguard.services.fusion.node:build",
        order=1,
    ),
    ServiceSpec(
        "reliability",
        "glareguard.services.reliability.node_settings:ReliabilityServiceSettings",
        "glareguard.services.reliability.node:build",
        order=2,
        errors={ModelError: "model_path"},
    ),
    ServiceSpec(
        "source",
        "glareguard.services.source.settings:SourceSettings",
        "glareguard.services.source.node:build",
        order=3,
        errors={RecordingError: "recording.path"},
    ),
    ServiceSpec(
        "compactor",
        "glareguard.services.compactor.node:CompactorSettings",
        "glareguard.services.compactor.node:build",
        order=4,
        optional=True,
    ),
    ServiceSpec(
        "ros",
        "glareguard.services.relay.node:RelaySettings",
        "glareguard.services.relay.node:build",
        order=5,
        optional=True,
        deployed=False,
    ),
)
SERVICES: dict[str, ServiceSpec] = {s.name: s for s in SPECS}
# `glareguard up`'s default set, consumers first so no early frame is lost
START_ORDER: tuple[str, ...] = tuple(s.name for s in sorted(SPECS, key=lambda s: s.order) if not s.optional)
# the services of one robot host in a deployment, in start order, and those with a zenoh user there
ROBOT_PIPELINE: tuple[str, ...] = tuple(n for n in START_ORDER if SERVICES[n].host == "robot")
ROBOT_DEPLOYED: tuple[str, ...] = tuple(
    s.name for s in sorted(SPECS, key=lambda s: s.order) if s.host == "robot" and s.deployed
)


def spec(name: str) -> ServiceSpec:
    try:
        return SERVICES[name]
    except KeyError:
        raise ConfigError(f"unknown service {name!r}; choose one of {', '.join(SERVICES)}") from None
