"""The one msgpack codec of the wire.

A payload is one msgpack map: ``{"type": <message name>, <the model's fields>...}`` where every array
field is ``{dtype, shape, data}`` (see ``schemas.arrays``). Every failure to decode — garbage bytes,
wrong type, wrong schema version, bad shapes, NaN, a payload over the size limit — raises
``SchemaError``; nothing else escapes ``decode``.
"""

from __future__ import annotations

from typing import Any, TypeVar

import msgpack
from pydantic import BaseModel, ValidationError

from glareguard.errors import SchemaError
from glareguard.schemas.messages import MESSAGE_TYPES, SCHEMA_VERSION

M = TypeVar("M", bound=BaseModel)

# A full 848x480 frame with RGB and float32 depth is ~2.8 MB; 16 MiB leaves room for 1280x720.
DEFAULT_MAX_BYTES = 16 * 1024 * 1024


def encode(msg: BaseModel, max_bytes: int = DEFAULT_MAX_BYTES) -> bytes:
    """Serialise ``msg`` (one of ``MESSAGE_TYPES``) to msgpack bytes."""
    name = getattr(type(msg), "TYPE", None)
    if name not in MESSAGE_TYPES:
        raise SchemaError(f"{type(msg).__name__} is not a wire message")
    body: dict[str, Any] = {"type": name}
    body.update(msg.model_dump(mode="python"))
    try:
        out: bytes = msgpack.packb(body, use_bin_type=True)
    except (TypeError, ValueError, OverflowError) as exc:
        raise SchemaError(f"cannot encode {name}: {exc}") from exc
    if len(out) > max_bytes:
        raise SchemaError(f"{name} encodes to {len(out)} bytes, over the {max_bytes}-byte limit")
    return out


def peek(payload: bytes | bytearray | memoryview, max_bytes: int = DEFAULT_MAX_BYTES) -> dict[str, Any]:
    """Unpack ``payload`` into its raw map (no validation beyond msgpack and the size limit)."""
    if len(payload) > max_bytes:
        raise SchemaError(f"payload of {len(payload)} bytes is over the {max_bytes}-byte limit")
    try:
        body = msgpack.unpackb(payload, raw=False, strict_map_key=True, use_list=True)
    except Exception as exc:  # msgpack raises a zoo of types (ExtraData, FormatError, ValueError, ...)
        raise SchemaError(f"payload is not valid msgpack: {type(exc).__name__}: {exc}") from exc
    if not isinstance(body, dict):
        raise SchemaError(f"payload must be a msgpack map, got {type(body).__name__}")
    return body


def seq_of(body: dict[str, Any]) -> int | None:
    """The header sequence number of a raw map, if it has a sane one (for logging rejects)."""
    header = body.get("header")
    seq = header.get("seq") if isinstance(header, dict) else None
    return seq if isinstance(seq, int) and not isinstance(seq, bool) else None


def decode(payload: bytes | bytearray | memoryview, model: type[M], max_bytes: int = DEFAULT_MAX_BYTES) -> M:
    """Decode and validate one ``model`` message; any problem raises ``SchemaError`` with the seq if known."""
    body = peek(payload, max_bytes)
    name = getattr(model, "TYPE", model.__name__)
    seq = seq_of(body)
    where = f" (seq {seq})" if seq is not None else ""
    kind = body.pop("type", None)
    if kind != name:
        raise SchemaError(f"expected a {name} message, got type {kind!r}{where}")
    header = body.get("header")
    version = header.get("schema_version") if isinstance(header, dict) else None
    if version != SCHEMA_VERSION:
        raise SchemaError(f"{name}{where}: schema version {version!r}, this build speaks {SCHEMA_VERSION}")
    try:
        return model.model_validate(body)
    except ValidationError as exc:
        first = exc.errors()[0]
        loc = ".".join(str(p) for p in first["loc"]) or "<message>"
        raise SchemaError(
            f"invalid {name}{where}: {loc}: {first['msg']} ({exc.error_count()} error(s))"
        ) from exc
