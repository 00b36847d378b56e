"""The message bus: one transport interface, a Zenoh implementation and an in-memory one for tests."""

from glareguard.bus.memory import MemoryHub, MemoryTransport
from glareguard.bus.ring import RingBuffer, Sample
from glareguard.bus.settings import BusSettings
from glareguard.bus.transport import Closeable, LivelinessWatch, Publisher, Subscription, Transport

__all__ = [
    "BusSettings",
    "Closeable",
    "LivelinessWatch",
    "MemoryHub",
    "MemoryTransport",
    "Publisher",
    "RingBuffer",
    "Sample",
    "Subscription",
    "Transport",
    "open_transport",
]


def open_transport(settings: BusSettings) -> Transport:
    """Open a Zenoh transport (imported lazily so pure code never loads zenoh)."""
    from glareguard.bus.zenoh_transport import ZenohTransport

    return ZenohTransport(settings)
