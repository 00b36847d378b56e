"""``camera.yaml``: ROS camera_info keys plus ``depth_scale`` (depth PNG units per metre)."""

from __future__ import annotations

from pathlib import Path

import yaml
from pydantic import ValidationError

from glareguard.camera import Intrinsics
from glareguard.errors import RecordingError


def write_camera_yaml(path: Path, k: Intrinsics, name: str = "d435") -> None:
    data = {
        "camera_name": name,
        "image_width": k.width,
        "image_height": k.height,
        "camera_matrix": {"rows": 3, "cols": 3, "data": [k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0]},
        "distortion_model": "plumb_bob",
        "distortion_coefficients": {"rows": 1, "cols": 5, "data": [0.0] * 5},
        "rectification_matrix": {"rows": 3, "cols": 3, "data": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]},
        "projection_matrix": {
            "rows": 3,
            "cols": 4,
            "data": [k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0],
        },
        "depth_scale": k.depth_scale,
    }
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")


def read_camera_yaml(path: Path) -> Intrinsics:
    if not path.is_file():
        raise RecordingError(f"missing camera file {path}")
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
        km = data["camera_matrix"]["data"]
        return Intrinsics(
            width=int(data["image_width"]),
            height=int(data["image_height"]),
            fx=float(km[0]),
            fy=float(km[4]),
            cx=float(km[2]),
            cy=float(km[5]),
            depth_scale=float(data.get("depth_scale", 1000.0)),
        )
    except (OSError, yaml.YAMLError, KeyError, TypeError, IndexError, ValueError, ValidationError) as exc:
        raise RecordingError(f"camera file {path} is not a valid camera_info YAML: {exc}") from exc
