"""The one exception hierarchy of glareguard.

Every error a user can cause or meet is a ``GlareguardError``. Low-level errors (OSError, zenoh,
onnxruntime, msgpack, pydantic) are translated at the boundary with ``raise ... from exc`` so the
original cause stays attached. Subclasses also derive from the matching builtin where one exists, so
callers that only know ``ValueError`` still catch bad input.
"""

from __future__ import annotations


class GlareguardError(Exception):
    """Base class of every error glareguard raises on purpose."""


class InputError(GlareguardError, ValueError):
    """An array, pose or argument handed to a pure core is malformed (shape, dtype, range, NaN)."""


class ConfigError(GlareguardError, ValueError):
    """A settings file or override is missing, unreadable or invalid."""


class RecordingError(GlareguardError):
    """A recording on disk is missing files, has mismatched lists or wrongly encoded images."""


class ModelError(GlareguardError):
    """A reliability model file is missing, truncated, or has the wrong inputs/outputs."""


class SchemaError(GlareguardError, ValueError):
    """A wire message does not decode, has the wrong schema version, or fails validation."""


class TransportError(GlareguardError):
    """The message bus (Zenoh) could not be opened, or a publish/subscribe failed."""


class ServiceError(GlareguardError):
    """A service failed to start or stopped unexpectedly."""
