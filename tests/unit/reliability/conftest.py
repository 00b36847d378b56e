"""Tiny ONNX models built with onnx.helper (no torch): shaped like DRM-Net, trivially computable."""

from __future__ import annotations

import json
from pathlib import Path

import pytest


def make_model(
    path: Path,
    channels: int = 5,
    height: int = 16,
    width: int = 32,
    out_shape: tuple[int, ...] | None = None,
    metadata: dict[str, object] | None = None,
) -> Path:
    """output = sigmoid(mean over channels of input): easy to predict by hand."""
    import onnx
    from onnx import TensorProto, helper

    inp = helper.make_tensor_value_info("input", TensorProto.FLOAT, [1, channels, height, width])
    out = helper.make_tensor_value_info(
        "reliability", TensorProto.FLOAT, list(out_shape or (1, 1, height, width))
    )
    nodes = [
        helper.make_node("ReduceMean", ["input"], ["m"], axes=[1], keepdims=1),
        helper.make_node("Sigmoid", ["m"], ["reliability"]),
    ]
    graph = helper.make_graph(nodes, "tiny", [inp], [out])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    if out_shape is None:
        onnx.checker.check_model(model)
    path.write_bytes(model.SerializeToString())
    if metadata is not None:
        path.with_suffix(".json").write_text(json.dumps(metadata), encoding="utf-8")
    return path


@pytest.fixture
def tiny_model(tmp_path: Path) -> Path:
    return make_model(
        tmp_path / "tiny.onnx",
        metadata={"model_id": "tiny", "in_channels": 5, "input_height": 16, "input_width": 32, "tau_r": 0.4},
    )
