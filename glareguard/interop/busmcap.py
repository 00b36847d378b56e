"""glareguard's own wire messages in MCAP files: ``glareguard record`` writes each bus payload on a
channel named ``/<key>`` with message encoding ``msgpack``; this reads them back (replay, tests)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

from glareguard.errors import RecordingError

BUS_ENCODING = "msgpack"


def iter_bus_messages(path: Path) -> Iterator[tuple[str, int, bytes]]:
    """``(key, log_time_ns, payload)`` of the raw bus messages recorded in an MCAP file, in time order."""
    from mcap.reader import make_reader

    try:
        with Path(path).open("rb") as fh:
            for _, channel, message in make_reader(fh).iter_messages(log_time_order=True):
                if channel.message_encoding == BUS_ENCODING:
                    yield channel.topic.lstrip("/"), int(message.log_time), bytes(message.data)
    except OSError as exc:
        raise RecordingError(f"cannot read {path}: {exc.strerror or exc}") from exc
    except Exception as exc:
        raise RecordingError(f"{path} is not a readable MCAP file: {exc}") from exc
