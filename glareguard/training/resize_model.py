"""A DRM-Net ONNX file re-declared at another input resolution, same weights.

DRM-Net is fully convolutional and its decoder upsamples by fixed scales (``Resize`` with scales, not
sizes), so only the graph's declared input and output shapes name a resolution. Each side must be a
multiple of 16 (four stride-2 stages whose skips are added back). Running the network on a coarser
input is the cheap-inference variant of ``docs/model.md``: fewer FLOPs for a measured accuracy cost.
"""

from __future__ import annotations

from pathlib import Path

from glareguard.errors import InputError, ModelError
from glareguard.services.reliability.model_file import read_metadata, write_metadata
from glareguard.training.arch import count_gflops

STRIDE = 16


def resize_model(src: Path, dst: Path, height: int, width: int, model_id: str | None = None) -> Path:
    """Write ``dst`` (+ ``.json``): ``src``'s graph and metadata with input/output (1, C, height, width).

    The metadata's ``metrics`` are dropped (they were measured at the old resolution; ``glareguard model
    card --update-model`` measures the new file's), and a ``resized_from`` entry names the source.
    """
    import onnx

    if height <= 0 or width <= 0 or height % STRIDE or width % STRIDE:
        raise InputError(f"input {height}x{width}: both sides must be positive multiples of {STRIDE}")
    meta = read_metadata(src)
    if meta is None:
        raise ModelError(f"{src} has no metadata file beside it")
    graph = onnx.load(str(src))
    if len(graph.graph.input) != 1 or len(graph.graph.output) != 1:
        raise ModelError(f"{src}: expected one input and one output")
    for value in (graph.graph.input[0], graph.graph.output[0]):
        dims = value.type.tensor_type.shape.dim
        if len(dims) != 4:
            raise ModelError(f"{src}: {value.name} is not (1, C, H, W)")
        dims[2].dim_value, dims[3].dim_value = height, width
    for node in graph.graph.node:
        if node.op_type == "Resize" and len(node.input) > 3 and node.input[3]:
            raise ModelError(f"{src}: a Resize takes explicit sizes; the graph is tied to its resolution")
    onnx.checker.check_model(graph)
    dst.parent.mkdir(parents=True, exist_ok=True)
    onnx.save(graph, str(dst))
    data = meta.model_dump()
    data.update(
        model_id=model_id or f"{meta.model_id}_{height}x{width}",
        input_height=height,
        input_width=width,
        gflops=round(count_gflops(meta.in_channels, height, width), 4),
        metrics={},
        resized_from={
            "model": src.name,
            "model_id": meta.model_id,
            "input_hw": [meta.input_height, meta.input_width],
        },
    )
    write_metadata(dst, type(meta).model_validate(data))
    return dst
