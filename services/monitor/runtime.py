"""The monitor as a service of the runtime (``glareguard.launch.registry``): bind the HTTP port first,
so a port already in use fails the start-up (naming ``port``) instead of a server that never answers."""

from __future__ import annotations

import socket
import threading

from glareguard.bus.transport import Transport
from glareguard.services.monitor.node import MonitorNode
from glareguard.services.monitor.settings import MonitorSettings


def check_port(host: str, port: int) -> None:
    """Raise ``OSError`` (EADDRINUSE, EADDRNOTAVAIL, ...) if ``host:port`` cannot be bound now."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as uvicorn binds
        sock.bind((host, port))


class MonitorService:
    def __init__(self, settings: MonitorSettings, transport: Transport) -> None:
        check_port(settings.host, settings.port)
        self.node = MonitorNode(settings, transport)
        self.settings = settings

    def run(self, stop: threading.Event) -> None:
        self.node.serve(stop)


def build(settings: MonitorSettings, transport: Transport) -> MonitorService:
    return MonitorService(settings, transport)
