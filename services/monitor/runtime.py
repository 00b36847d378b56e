"""The monitor as a service of the runtime (``glareguard.launch.registry``): it binds the HTTP port while
it is built, so a port already in use fails the start-up (naming ``port``) instead of a server that
never answers, and uvicorn then serves on that same socket."""

from __future__ import annotations

import socket
import threading

from glareguard.bus.transport import Transport
from glareguard.services.monitor.node import MonitorNode
from glareguard.services.monitor.settings import MonitorSettings


def bind_port(host: str, port: int) -> socket.socket:
    """A listening socket on ``host:port``; ``OSError`` (EADDRINUSE, EADDRNOTAVAIL, ...) when it cannot be."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as uvicorn binds
        sock.bind((host, port))
        sock.listen(128)
    except OSError:
        sock.close()
        raise
    return sock


class MonitorService:
    def __init__(self, settings: MonitorSettings, transport: Transport) -> None:
        self.sock = bind_port(settings.host, settings.port)
        try:
            self.node = MonitorNode(settings, transport)
        except BaseException:
            self.sock.close()
            raise
        self.settings = settings

    def run(self, stop: threading.Event) -> None:
        self.node.serve(stop, self.sock)

    def close(self) -> None:
        self.sock.close()


def build(settings: MonitorSettings, transport: Transport) -> MonitorService:
    return MonitorService(settings, transport)
