"""The wire contract: message models, the msgpack codec and key expressions."""

from glareguard.schemas.codec import DEFAULT_MAX_BYTES, decode, encode
from glareguard.schemas.messages import (
    MESSAGE_TYPES,
    SCHEMA_VERSION,
    CameraInfo,
    Costmap,
    Header,
    Heartbeat,
    ReliabilityMap,
    RgbdFrame,
    SlowdownTrigger,
)

__all__ = [
    "DEFAULT_MAX_BYTES",
    "MESSAGE_TYPES",
    "SCHEMA_VERSION",
    "CameraInfo",
    "Costmap",
    "Header",
    "Heartbeat",
    "ReliabilityMap",
    "RgbdFrame",
    "SlowdownTrigger",
    "decode",
    "encode",
]
