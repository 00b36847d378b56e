"""Run one service in this process from a settings file in ``deploy/`` plus ``key=value`` overrides.

SIGINT/SIGTERM set a stop event; the node finishes its current step, announces ``stopping`` and the
Zenoh session closes (every handle is a context manager), so the process exits within a second.
"""

from __future__ import annotations

import logging
import os
import signal
import threading
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from pydantic import BaseModel

from glareguard.errors import ConfigError
from glareguard.settings import load_settings

SERVICES = ("source", "reliability", "fusion", "monitor", "ros")


def settings_model(name: str) -> type[BaseModel]:
    if name == "source":
        from services.source.settings import SourceSettings

        return SourceSettings
    if name == "reliability":
        from services.reliability.node_settings import ReliabilityServiceSettings

        return ReliabilityServiceSettings
    if name == "fusion":
        from services.fusion.node_settings import FusionServiceSettings

        return FusionServiceSettings
    if name == "monitor":
        from services.monitor.settings import MonitorSettings

        return MonitorSettings
    if name == "ros":
        from glareguard.interop.relay import RelaySettings

        return RelaySettings
    raise ConfigError(f"unknown service {name!r}; choose one of {', '.join(SERVICES)}")


def load_service_settings(name: str, path: Path | None, overrides: Iterable[str] = ()) -> Any:
    """The service's settings; a relative ``bus.config_file`` is resolved against the settings file."""
    settings: Any = load_settings(settings_model(name), path, overrides)
    cfg = settings.bus.config_file
    if cfg is not None and not cfg.is_absolute() and path is not None:
        candidate = (path.parent / cfg).resolve()
        settings.bus.config_file = candidate if candidate.exists() else cfg.resolve()
    if settings.bus.config_file is not None and not settings.bus.config_file.is_file():
        raise ConfigError(f"zenoh config file {settings.bus.config_file} does not exist")
    return settings


def install_stop_handlers(stop: threading.Event) -> None:
    def handler(signum: int, frame: object) -> None:
        stop.set()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)


def run_service(name: str, settings: Any, stop: threading.Event | None = None) -> None:
    """Open the transport, build the node and run it until ``stop`` (or SIGINT/SIGTERM)."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # numpy's BLAS threads fight the other core
    from glareguard.bus.zenoh_transport import ZenohTransport

    stop = stop or threading.Event()
    if threading.current_thread() is threading.main_thread():
        install_stop_handlers(stop)
    log = logging.getLogger(f"glareguard.{name}")
    with ZenohTransport(settings.bus) as bus:
        if name == "source":
            from services.source.frames import make_provider
            from services.source.node import SourceNode

            provider = make_provider(settings)
            try:
                n = SourceNode(settings, bus, provider).run(stop)
            finally:
                provider.close()
            log.info("published %d frames", n)
        elif name == "reliability":
            from services.reliability.estimator import ReliabilityEstimator
            from services.reliability.node import ReliabilityNode

            est = ReliabilityEstimator(settings.model_path, settings.threads, settings.providers)
            ReliabilityNode(settings, bus, est).run(stop)
        elif name == "fusion":
            from services.fusion.node import FusionNode

            FusionNode(settings, bus).run(stop)
        elif name == "monitor":
            from services.monitor.node import MonitorNode

            node = MonitorNode(settings, bus)
            log.info("monitor on http://%s:%d", settings.host, settings.port)
            node.serve(stop)
        elif name == "ros":
            from glareguard.interop.relay import run_relay

            log.info("ros relay: %s", run_relay(settings, stop))
        else:
            raise ConfigError(f"unknown service {name!r}")
