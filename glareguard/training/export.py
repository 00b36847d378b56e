"""Export a trained DRM-Net to ONNX (concat-free, batch norm folded) and check parity with PyTorch."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt
import torch

from glareguard.errors import ModelError
from glareguard.training.arch import INPUT_HEIGHT, INPUT_WIDTH
from glareguard.training.model import DRMNet, fold_for_inference

INPUT_NAME = "input"
OUTPUT_NAME = "reliability"
OPSET = 17


def export_onnx(
    model: DRMNet,
    path: Path,
    height: int = INPUT_HEIGHT,
    width: int = INPUT_WIDTH,
    opset: int = OPSET,
) -> None:
    """Write ``model`` (eval semantics) as an ONNX graph with input (1, C, H, W) and output (1, 1, H, W).

    The batch dimension is fixed at 1, which lets ONNX Runtime plan static shapes.
    """
    import onnx

    folded = fold_for_inference(model).cpu()
    dummy = torch.zeros(1, model.in_channels, height, width)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with torch.no_grad():
        torch.onnx.export(
            folded,
            (dummy,),
            str(tmp),
            input_names=[INPUT_NAME],
            output_names=[OUTPUT_NAME],
            opset_version=opset,
            dynamo=False,
            do_constant_folding=True,
        )
    try:
        proto = onnx.load(str(tmp))
        onnx.checker.check_model(proto)
        tmp.replace(path)
    except OSError as exc:
        raise ModelError(f"cannot write ONNX model {path}: {exc.strerror or exc}") from exc


def torch_reference(model: DRMNet, batch: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
    """Eval-mode PyTorch output of the unfolded model for a (1, C, H, W) float32 batch."""
    was = model.training
    model.eval()
    with torch.no_grad():
        out = np.asarray(model(torch.from_numpy(batch)).numpy(), dtype=np.float32)
    model.train(was)
    return out


def parity_max_abs_diff(model: DRMNet, onnx_path: Path, seed: int = 0, samples: int = 2) -> float:
    """Largest |ONNX Runtime - PyTorch| over ``samples`` random inputs (the export test asks < 1e-4)."""
    import onnxruntime as ort

    sess = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    shape = sess.get_inputs()[0].shape
    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(samples):
        x = rng.random((1, model.in_channels, int(shape[2]), int(shape[3])), dtype=np.float32)
        ref = torch_reference(model, x)
        got = sess.run([OUTPUT_NAME], {INPUT_NAME: x})[0]
        worst = max(worst, float(np.max(np.abs(got - ref))))
    return worst


def export_model(
    model: DRMNet,
    path: Path,
    tau_r: float,
    metrics: dict[str, object] | None = None,
    extra: dict[str, object] | None = None,
    model_id: str = "drm_net",
    depth_norm_m: float = 5.0,
    depth_clip_m: float = 10.0,
    input_hw: tuple[int, int] = (INPUT_HEIGHT, INPUT_WIDTH),
) -> float:
    """Export ``model`` to ``path`` with its ``.json`` metadata; returns the ORT-vs-PyTorch parity.

    Raises ``ModelError`` when the exported graph differs from PyTorch by 1e-4 or more.
    """
    from glareguard.services.reliability.model_file import ModelMetadata, write_metadata
    from glareguard.training.arch import count_gflops, count_weights
    from glareguard.training.model import parameter_count

    export_onnx(model, path, input_hw[0], input_hw[1])
    parity = parity_max_abs_diff(model, path)
    if not parity < 1e-4:
        raise ModelError(f"exported {path} differs from PyTorch by {parity:.2e} (>= 1e-4)")
    meta = ModelMetadata(
        model_id=model_id,
        in_channels=model.in_channels,
        input_height=input_hw[0],
        input_width=input_hw[1],
        depth_norm_m=depth_norm_m,
        depth_clip_m=depth_clip_m,
        tau_r=float(min(max(tau_r, 0.0), 1.0)),
        weights=count_weights(model.in_channels),
        parameters=parameter_count(model),
        gflops=round(count_gflops(model.in_channels, input_hw[0], input_hw[1]), 4),
        metrics=dict(metrics or {}),
        **(extra or {}),
    )
    meta_extra = meta.model_dump()
    meta_extra["opset"] = OPSET
    meta_extra["parity_max_abs_diff"] = parity
    write_metadata(path, ModelMetadata.model_validate(meta_extra))
    return parity
