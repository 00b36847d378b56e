"""Load pydantic settings models from YAML/JSON files plus dotted overrides.

Nothing here reads the environment: a service gets its settings from a file in ``deploy/`` (or the
model's defaults) and explicit ``key.sub=value`` overrides from the command line.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from glareguard.errors import ConfigError

M = TypeVar("M", bound=BaseModel)


def read_mapping(path: Path) -> dict[str, Any]:
    """Read a YAML or JSON file whose top level is a mapping."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot read settings file {path}: {exc.strerror or exc}") from exc
    try:
        data = json.loads(text) if path.suffix == ".json" else yaml.safe_load(text)
    except (yaml.YAMLError, json.JSONDecodeError) as exc:
        raise ConfigError(
            f"settings file {path} is not valid {path.suffix.lstrip('.') or 'YAML'}: {exc}"
        ) from exc
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(
            f"settings file {path} must hold a mapping at the top level, got {type(data).__name__}"
        )
    return data


def apply_overrides(data: Mapping[str, Any], overrides: Iterable[str]) -> dict[str, Any]:
    """Apply ``a.b.c=value`` overrides; values are parsed as YAML scalars (``0.3``, ``true``, ``[1,2]``)."""
    out: dict[str, Any] = json.loads(json.dumps(data))
    for item in overrides:
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"override {item!r} is not of the form key.sub=value")
        try:
            value = yaml.safe_load(raw)
        except yaml.YAMLError as exc:
            raise ConfigError(f"override {item!r} has an unparsable value: {exc}") from exc
        node = out
        parts = key.strip().split(".")
        for part in parts[:-1]:
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise ConfigError(f"override {item!r}: {part!r} is not a section")
            node = child
        node[parts[-1]] = value
    return out


def _has_path(data: Mapping[str, Any], parts: list[str]) -> bool:
    node: Any = data
    for part in parts:
        if not isinstance(node, Mapping) or part not in node:
            return False
        node = node[part]
    return True


def origin_of(
    key: str,
    path: Path | None,
    file_data: Mapping[str, Any],
    overrides: Iterable[str],
    origins: Mapping[str, str] | None = None,
) -> str:
    """Where the value of dotted ``key`` came from: the override (or the flag behind it), the settings
    file, or the model's default. An override of a section (``a=...``) covers its keys (``a.b``)."""
    parts = key.split(".")
    for item in reversed(list(overrides)):  # the last override of a key wins, so it is the one to name
        okey = item.partition("=")[0].strip()
        oparts = okey.split(".")
        if parts[: len(oparts)] == oparts or oparts[: len(parts)] == parts:
            label = (origins or {}).get(okey)
            return f"from {label}" if label else f"from --set {item}"
    if path is not None and _has_path(file_data, parts):
        return f"from {path}"
    return "the default"


def describe_validation_error(
    exc: ValidationError,
    path: Path | None,
    file_data: Mapping[str, Any],
    overrides: Iterable[str],
    origins: Mapping[str, str] | None = None,
) -> str:
    """One line per problem: ``key=value (from where): what is wrong``, joined with ``; ``."""
    items = list(overrides)
    lines = []
    for err in exc.errors():
        loc = [str(p) for p in err.get("loc", ()) if not isinstance(p, int)] or ["(top level)"]
        key = ".".join(loc)
        value = err.get("input")
        shown = repr(value) if not isinstance(value, dict) else "{...}"
        if len(shown) > 80:
            shown = shown[:77] + "..."
        lines.append(f"{key}={shown} ({origin_of(key, path, file_data, items, origins)}): {err['msg']}")
    return "; ".join(lines)


def load_settings(
    model: type[M],
    path: Path | None = None,
    overrides: Iterable[str] = (),
    origins: Mapping[str, str] | None = None,
    label: str | None = None,
) -> M:
    """Build ``model`` from an optional file and overrides; invalid values raise ``ConfigError``.

    The error is one line that names each bad setting, its value and where it came from (the file,
    an override, or the flag ``origins`` maps the override's key to); ``label`` (e.g. the service
    name) starts the line.
    """
    items = list(overrides)
    file_data = read_mapping(path) if path is not None else {}
    data = apply_overrides(file_data, items)
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        what = label or model.__name__
        detail = describe_validation_error(exc, path, file_data, items, origins)
        raise ConfigError(f"invalid {what} settings: {detail}") from exc
