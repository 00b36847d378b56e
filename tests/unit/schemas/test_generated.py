"""The committed JSON Schemas and AsyncAPI document must match the models."""

from __future__ import annotations

import json
from pathlib import Path

import yaml

from glareguard.schemas import keys
from glareguard.schemas.generate import SCHEMA_DIR, drift, render, write


def test_committed_documents_match_the_models() -> None:
    stale = drift()
    assert stale == [], f"regenerate with `glareguard schemas generate`: {stale}"


def test_drift_is_detected(tmp_path: Path) -> None:
    write(tmp_path)
    assert drift(tmp_path) == []
    (tmp_path / "Costmap.schema.json").write_text("{}\n", encoding="utf-8")
    (tmp_path / "asyncapi.yaml").unlink()
    assert sorted(drift(tmp_path)) == ["Costmap.schema.json", "asyncapi.yaml"]


def test_asyncapi_document_shape() -> None:
    doc = yaml.safe_load(render()["asyncapi.yaml"])
    assert doc["asyncapi"] == "3.0.0"
    assert doc["channels"]["costmap"]["address"] == "glareguard/{robot_id}/costmap"
    for name, msg in doc["components"]["messages"].items():
        ref = msg["payload"]["$ref"].removeprefix("./")
        schema = json.loads((SCHEMA_DIR / ref).read_text(encoding="utf-8"))
        assert schema["properties"]["type"] == {"const": name, "description": "message type tag"}
    for op in doc["operations"].values():
        assert op["channel"]["$ref"].removeprefix("#/channels/") in doc["channels"]


def test_key_expressions() -> None:
    assert keys.costmap("r1") == "glareguard/r1/costmap"
    assert keys.status("r1", "fusion") == "glareguard/r1/status/fusion"
    assert keys.alive("r1") == "glareguard/r1/alive/*"
    assert keys.service_of("glareguard/r1/alive/fusion") == "fusion"
    for bad in ("", "a/b", "a*", "x" * 65):
        try:
            keys.rgbd(bad)
        except ValueError:
            continue
        raise AssertionError(f"robot id {bad!r} accepted")
