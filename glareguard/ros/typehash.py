"""REP-2011 type descriptions and RIHS01 type hashes, computed from the message definitions.

A ROS 2 (Iron and later) type hash is ``RIHS01_`` + the hex SHA-256 of a JSON rendering of the
type's description: the type's own fields plus every type it references (transitively, sorted by
name, each listed once), with default values left out. The JSON is what
``rosidl_generator_type_description`` writes: ``json.dumps(..., separators=(", ", ": "))`` with keys
in the order ``type_name, fields`` / ``name, type`` / ``type_id, capacity, string_capacity,
nested_type_name``. The field type ids are those of ``type_description_interfaces/FieldType``.

rmw_zenoh puts the hash into every data key and liveliness token; a subscriber whose hash differs
does not match the key, so a wrong hash means Nav2 silently never sees the map.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from typing import Any

from glareguard.errors import SchemaError

# type_description_interfaces/msg/FieldType constants.
_PRIMITIVE_IDS: dict[str, int] = {
    "int8": 2,
    "uint8": 3,
    "int16": 4,
    "uint16": 5,
    "int32": 6,
    "uint32": 7,
    "int64": 8,
    "uint64": 9,
    "float32": 10,
    "float64": 11,
    "char": 13,
    "wchar": 14,
    "bool": 15,
    "byte": 16,
    "string": 17,
    "wstring": 18,
}
_NESTED_TYPE = 1
_ARRAY_OFFSET = 48
_BOUNDED_SEQUENCE_OFFSET = 96
_UNBOUNDED_SEQUENCE_OFFSET = 144


@dataclass(frozen=True)
class FieldDef:
    """One field: ``base`` is a primitive name or a ``pkg/msg/Type`` name; ``sequence`` marks ``T[]``."""

    name: str
    base: str
    sequence: bool = False


# The .msg definitions glareguard speaks (Jazzy; the same text in Humble).
MESSAGE_DEFINITIONS: dict[str, tuple[FieldDef, ...]] = {
    "builtin_interfaces/msg/Time": (FieldDef("sec", "int32"), FieldDef("nanosec", "uint32")),
    "std_msgs/msg/Header": (
        FieldDef("stamp", "builtin_interfaces/msg/Time"),
        FieldDef("frame_id", "string"),
    ),
    "geometry_msgs/msg/Point": (FieldDef("x", "float64"), FieldDef("y", "float64"), FieldDef("z", "float64")),
    "geometry_msgs/msg/Quaternion": (
        FieldDef("x", "float64"),
        FieldDef("y", "float64"),
        FieldDef("z", "float64"),
        FieldDef("w", "float64"),
    ),
    "geometry_msgs/msg/Pose": (
        FieldDef("position", "geometry_msgs/msg/Point"),
        FieldDef("orientation", "geometry_msgs/msg/Quaternion"),
    ),
    "nav_msgs/msg/MapMetaData": (
        FieldDef("map_load_time", "builtin_interfaces/msg/Time"),
        FieldDef("resolution", "float32"),
        FieldDef("width", "uint32"),
        FieldDef("height", "uint32"),
        FieldDef("origin", "geometry_msgs/msg/Pose"),
    ),
    "nav_msgs/msg/OccupancyGrid": (
        FieldDef("header", "std_msgs/msg/Header"),
        FieldDef("info", "nav_msgs/msg/MapMetaData"),
        FieldDef("data", "int8", sequence=True),
    ),
    "nav2_msgs/msg/SpeedLimit": (
        FieldDef("header", "std_msgs/msg/Header"),
        FieldDef("percentage", "bool"),
        FieldDef("speed_limit", "float64"),
    ),
}


def _field_type(f: FieldDef) -> dict[str, Any]:
    if f.base in _PRIMITIVE_IDS:
        type_id, nested = _PRIMITIVE_IDS[f.base], ""
    else:
        type_id, nested = _NESTED_TYPE, f.base
    if f.sequence:
        type_id += _UNBOUNDED_SEQUENCE_OFFSET
    return {"type_id": type_id, "capacity": 0, "string_capacity": 0, "nested_type_name": nested}


def _individual(type_name: str, definitions: dict[str, tuple[FieldDef, ...]]) -> dict[str, Any]:
    try:
        fields = definitions[type_name]
    except KeyError as exc:
        raise SchemaError(f"no message definition for {type_name!r}") from exc
    return {
        "type_name": type_name,
        "fields": [{"name": f.name, "type": _field_type(f)} for f in fields],
    }


def type_description(
    type_name: str, definitions: dict[str, tuple[FieldDef, ...]] = MESSAGE_DEFINITIONS
) -> dict[str, Any]:
    """The hashable REP-2011 ``TypeDescription`` of ``type_name`` (defaults omitted)."""
    seen: set[str] = set()
    stack = [type_name]
    while stack:
        name = stack.pop()
        for f in definitions.get(name, ()):
            if f.base not in _PRIMITIVE_IDS and f.base not in seen:
                seen.add(f.base)
                stack.append(f.base)
    seen.discard(type_name)
    return {
        "type_description": _individual(type_name, definitions),
        "referenced_type_descriptions": [_individual(n, definitions) for n in sorted(seen)],
    }


def type_hash(type_name: str, definitions: dict[str, tuple[FieldDef, ...]] = MESSAGE_DEFINITIONS) -> str:
    """``RIHS01_<sha256 hex>`` of ``type_name``, e.g. ``type_hash("nav_msgs/msg/OccupancyGrid")``."""
    text = json.dumps(type_description(type_name, definitions), separators=(", ", ": "), sort_keys=False)
    return "RIHS01_" + hashlib.sha256(text.encode("utf-8")).hexdigest()
