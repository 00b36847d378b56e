"""The ROS 2 / Foxglove relay as a service of the runtime (``registry.SERVICES["ros"]``)."""

from __future__ import annotations

import threading
from typing import Any

from glareguard.interop.relay import RelaySettings, run_relay


class RelayService:
    """Runs ``run_relay``; the relay opens its sinks (and its own bus session) when it starts."""

    def __init__(self, settings: RelaySettings) -> None:
        self.settings = settings

    def run(self, stop: threading.Event) -> dict[str, int]:
        return run_relay(self.settings, stop)


def build(settings: RelaySettings, transport: Any) -> RelayService:
    return RelayService(settings)
