"""The DRM-Net model file: ONNX graph plus ``<name>.json`` metadata, loaded and validated at start-up.

The metadata holds everything inference needs besides the graph (input size, channel layout, depth
normalisation, tau_R chosen on validation) and what ``glareguard model info`` reports (weights, GFLOPs,
metrics, training budget). A model without a JSON file gets the defaults below and the input size read
from its graph. Every failure names the file and what is wrong, as a ``ModelError``.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError

import glareguard
from glareguard.errors import ModelError

# The shipped model is package data of glareguard (pyproject: models/*.onnx, *.json, *.md).
MODELS_DIR = Path(glareguard.__file__).resolve().parent / "models"
DEFAULT_MODEL_PATH = MODELS_DIR / "drm_net.onnx"
# drm_net: the paper's 320x240 input. drm_net_fast: the same weights on a 224x128 input (about a third
# of the FLOPs) for CPUs that serve several cameras; its accuracy is in its JSON and docs/model.md.
SHIPPED_MODELS = ("drm_net", "drm_net_fast")


def shipped_model_path(name: str) -> Path:
    """Path of a shipped model by name (one of ``SHIPPED_MODELS``)."""
    if name not in SHIPPED_MODELS:
        raise ModelError(f"no shipped model {name!r} (have {', '.join(SHIPPED_MODELS)})")
    return MODELS_DIR / f"{name}.onnx"


INPUT_NAME = "input"
OUTPUT_NAME = "reliability"


class ModelMetadata(BaseModel):
    """Contents of ``drm_net.json``.

    Input tensor (1, C, H, W) float32, channels in order: R/255, G/255, B/255, depth_m / depth_norm_m
    (clipped to depth_clip_m, holes 0), then for C = 5 |D_t - D_t-1| / depth_norm_m (0 where either
    frame is a hole or there is no previous frame). Output (1, 1, H, W) reliability in [0, 1].
    """

    model_config = ConfigDict(extra="allow")

    model_id: str = "drm_net"
    in_channels: int = Field(default=5, ge=4, le=5)
    input_height: int = Field(default=240, gt=0)
    input_width: int = Field(default=320, gt=0)
    depth_norm_m: float = Field(default=5.0, gt=0)
    depth_clip_m: float = Field(default=10.0, gt=0)
    tau_r: float = Field(default=0.3, ge=0, le=1)
    weights: int | None = None
    parameters: int | None = None
    gflops: float | None = None
    metrics: dict[str, Any] = Field(default_factory=dict)


def file_sha256(path: Path) -> str:
    """SHA-256 of a file: ties figures and records to the exact model bytes they were measured on."""
    h = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def metadata_path(model_path: Path) -> Path:
    """``drm_net.onnx`` -> ``drm_net.json``."""
    return model_path.with_suffix(".json")


def read_metadata(model_path: Path) -> ModelMetadata | None:
    """The model's JSON metadata, or None when the file has none."""
    path = metadata_path(model_path)
    if not path.exists():
        return None
    try:
        return ModelMetadata.model_validate(json.loads(path.read_text(encoding="utf-8")))
    except (OSError, json.JSONDecodeError, ValidationError) as exc:
        raise ModelError(f"model metadata {path} is unreadable or invalid: {exc}") from exc


def write_metadata(model_path: Path, meta: ModelMetadata) -> Path:
    """Write ``meta`` beside ``model_path``; returns the JSON path."""
    path = metadata_path(model_path)
    path.write_text(json.dumps(meta.model_dump(), indent=2, sort_keys=True) + "\n", encoding="utf-8")
    return path


def check_model_file(model_path: Path) -> None:
    """Raise ``ModelError`` if the file is missing, empty or plainly not an ONNX protobuf."""
    if not model_path.exists():
        raise ModelError(f"model file {model_path} does not exist")
    if not model_path.is_file():
        raise ModelError(f"model file {model_path} is not a regular file")
    size = model_path.stat().st_size
    if size < 64:
        raise ModelError(f"model file {model_path} is truncated ({size} bytes)")


def check_io(
    model_path: Path,
    inputs: list[tuple[str, list[Any]]],
    outputs: list[tuple[str, list[Any]]],
    meta: ModelMetadata,
) -> None:
    """Check graph inputs/outputs (name, shape) against what the metadata promises."""
    want_in = [1, meta.in_channels, meta.input_height, meta.input_width]
    want_out = [1, 1, meta.input_height, meta.input_width]
    if len(inputs) != 1 or len(outputs) != 1:
        raise ModelError(
            f"model file {model_path} has {len(inputs)} inputs and {len(outputs)} outputs; "
            "DRM-Net has exactly one of each"
        )
    (in_name, in_shape), (out_name, out_shape) = inputs[0], outputs[0]
    if list(in_shape) != want_in:
        raise ModelError(
            f"model file {model_path}: input {in_name!r} has shape {in_shape}, expected {want_in}"
        )
    if list(out_shape) != want_out:
        raise ModelError(
            f"model file {model_path}: output {out_name!r} has shape {out_shape}, expected {want_out}"
        )
