"""The compact costmap encoding for links between hosts, chosen per subscriber (part of the wire).

The fusion service publishes every costmap in full on ``glareguard/<robot>/costmap`` (msgpack, ~115 KB
for the default 240 x 240 window: occupancy int8 + costs uint8). A costmap is mostly long runs of
unknown (255) and free (0), so the compactor service on the robot host (``services/compactor``) republishes
each one deflated on ``glareguard/<robot>/costmap/zlib``. Zenoh only sends a key across a link when
somebody on the far side subscribes to it, so each subscriber picks: the full key (no decode cost), or
the compact one (fewer bytes on the link). ``glareguard bench fleet`` measures the ratio.

Wire format of the compact key: ``b"GGZ1"`` + zlib stream (level 1) of the full msgpack payload.
Decoding refuses to inflate past ``max_bytes`` (a bomb cannot exhaust memory).
"""

from __future__ import annotations

import zlib
from typing import Literal

from glareguard.errors import SchemaError
from glareguard.schemas import codec, keys

Encoding = Literal["full", "zlib"]
ENCODINGS: tuple[Encoding, ...] = ("full", "zlib")
MAGIC = b"GGZ1"
LEVEL = 1  # measured: level 1 is within a few % of level 6's ratio on costmaps at a fraction of the time


def costmap_key(robot_id: str, encoding: Encoding = "full") -> str:
    """Key of ``robot_id``'s costmaps in ``encoding``."""
    base = keys.costmap(robot_id)
    if encoding == "full":
        return base
    if encoding == "zlib":
        return f"{base}/zlib"
    raise ValueError(f"unknown costmap encoding {encoding!r}; choose one of {ENCODINGS}")


def compress(payload: bytes) -> bytes:
    return MAGIC + zlib.compress(payload, LEVEL)


def decompress(data: bytes, max_bytes: int = codec.DEFAULT_MAX_BYTES) -> bytes:
    """The full msgpack payload of a compact costmap; ``SchemaError`` when it is not one."""
    if not data.startswith(MAGIC):
        raise SchemaError("not a compact costmap (missing GGZ1 header)")
    inflater = zlib.decompressobj()
    try:
        out = inflater.decompress(data[len(MAGIC) :], max_bytes)
    except zlib.error as exc:
        raise SchemaError(f"compact costmap does not inflate: {exc}") from exc
    if inflater.unconsumed_tail:
        raise SchemaError(f"compact costmap inflates past {max_bytes} bytes")
    if not inflater.eof:
        raise SchemaError("compact costmap is truncated")
    return out


def payload_of(data: bytes, encoding: Encoding, max_bytes: int = codec.DEFAULT_MAX_BYTES) -> bytes:
    """The full msgpack payload of a sample received on the ``encoding`` key."""
    return data if encoding == "full" else decompress(data, max_bytes)
