"""DRM-Net inference through ONNX Runtime: preprocess -> infer -> postprocess, plus the estimator.

``preprocess``, ``infer`` and ``postprocess`` are pure functions (``infer`` takes any object with
ONNX Runtime's ``run`` method, so tests pass a fake session). ``ReliabilityEstimator`` loads and
validates the model once in ``setup()`` and chains the three per frame.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal, Protocol

import numpy as np
import numpy.typing as npt

from glareguard.errors import InputError, ModelError
from glareguard.services.reliability.kernels import fill_input, upsample_quantised
from glareguard.services.reliability.model_file import (
    DEFAULT_MODEL_PATH,
    INPUT_NAME,
    OUTPUT_NAME,
    ModelMetadata,
    check_io,
    check_model_file,
    file_sha256,
    read_metadata,
)
from glareguard.services.reliability.resize import resize_bilinear, resize_nearest

F32 = npt.NDArray[np.float32]
GPU_PROVIDERS = ("TensorrtExecutionProvider", "CUDAExecutionProvider")


class Session(Protocol):
    """The part of ``onnxruntime.InferenceSession`` that ``infer`` uses."""

    def run(self, output_names: list[str] | None, input_feed: dict[str, Any]) -> list[Any]: ...


def _check_depth(depth_m: npt.NDArray[Any], name: str) -> None:
    if depth_m.ndim != 2:
        raise InputError(f"{name} must have shape (H, W), got {depth_m.shape}")
    if not np.issubdtype(depth_m.dtype, np.floating):
        raise InputError(f"{name} must be float32 metres, got dtype {depth_m.dtype}")
    if not np.all(np.isfinite(depth_m)):
        raise InputError(f"{name} contains NaN or inf (mark missing depth with 0.0)")
    if np.any(depth_m < 0):
        raise InputError(f"{name} contains negative depth")


def preprocess(
    rgb: npt.NDArray[np.uint8] | None,
    depth_m: F32,
    prev_depth_m: F32 | None,
    meta: ModelMetadata,
) -> F32:
    """Network input (1, C, h, w) float32 from one frame at any resolution (see ``ModelMetadata``).

    ``rgb`` uint8 (H', W', 3) may have another resolution than depth (it is resized separately) or be
    None (missing colour frame: the RGB channels are 0). ``depth_m`` float32 (H, W) metres, 0 = hole;
    ``prev_depth_m`` the previous frame's depth of the same shape, or None.
    """
    _check_depth(depth_m, "depth_m")
    if prev_depth_m is not None and meta.in_channels == 5:
        _check_depth(prev_depth_m, "prev_depth_m")
    return _network_input(rgb, depth_m, prev_depth_m, 1.0, meta)


def preprocess_units(
    rgb: npt.NDArray[np.uint8] | None,
    depth_units: npt.NDArray[np.uint16],
    prev_units: npt.NDArray[np.uint16] | None,
    depth_scale: float,
    meta: ModelMetadata,
) -> F32:
    """``preprocess`` of uint16 depth in ``1 / depth_scale`` metres (the wire's form), same values as
    ``preprocess(rgb, units * float32(1 / depth_scale), ...)`` without converting the frame to float."""
    for arr, name in ((depth_units, "depth_units"), (prev_units, "prev_units")):
        if arr is not None and (arr.ndim != 2 or arr.dtype != np.uint16):
            raise InputError(f"{name} must be uint16 of shape (H, W), got {arr.dtype} {arr.shape}")
    if not depth_scale > 0 or not np.isfinite(depth_scale):
        raise InputError(f"depth_scale must be a positive number, got {depth_scale}")
    return _network_input(rgb, depth_units, prev_units, float(np.float32(1.0 / depth_scale)), meta)


def _network_input(
    rgb: npt.NDArray[np.uint8] | None,
    depth: F32 | npt.NDArray[np.uint16],
    prev: F32 | npt.NDArray[np.uint16] | None,
    unit_m: float,
    meta: ModelMetadata,
) -> F32:
    if rgb is not None and (rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8):
        raise InputError(f"rgb must be uint8 (H, W, 3), got {rgb.dtype} {rgb.shape}")
    if prev is not None and meta.in_channels == 5 and prev.shape != depth.shape:
        raise InputError(f"previous depth {prev.shape} and depth {depth.shape} differ in shape")
    out = np.zeros((1, meta.in_channels, meta.input_height, meta.input_width), dtype=np.float32)
    fill_input(out, rgb, depth, prev, unit_m, meta.depth_clip_m, meta.depth_norm_m)
    return out


def preprocess_numpy(
    rgb: npt.NDArray[np.uint8] | None,
    depth_m: F32,
    prev_depth_m: F32 | None,
    meta: ModelMetadata,
) -> F32:
    """The plain-numpy recipe ``preprocess`` compiles (``kernels.fill_input``); tests check both agree."""
    _check_depth(depth_m, "depth_m")
    h, w = meta.input_height, meta.input_width
    out = np.zeros((1, meta.in_channels, h, w), dtype=np.float32)
    if rgb is not None:
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise InputError(f"rgb must be uint8 (H, W, 3), got {rgb.dtype} {rgb.shape}")
        out[0, :3] = np.moveaxis(resize_bilinear(rgb, h, w), 2, 0) * np.float32(1.0 / 255.0)
    d = np.minimum(resize_nearest(depth_m, h, w).astype(np.float32), np.float32(meta.depth_clip_m))
    out[0, 3] = d / np.float32(meta.depth_norm_m)
    if meta.in_channels == 5 and prev_depth_m is not None:
        _check_depth(prev_depth_m, "prev_depth_m")
        if prev_depth_m.shape != depth_m.shape:
            raise InputError(f"prev_depth_m {prev_depth_m.shape} and depth_m {depth_m.shape} differ in shape")
        p = np.minimum(resize_nearest(prev_depth_m, h, w).astype(np.float32), np.float32(meta.depth_clip_m))
        both = (d > 0) & (p > 0)
        out[0, 4] = np.where(both, np.abs(d - p), 0.0) / np.float32(meta.depth_norm_m)
    return out


def infer(session: Session, batch: F32) -> F32:
    """Run the network on a (1, C, h, w) batch; returns (h, w) float32."""
    try:
        result = session.run([OUTPUT_NAME], {INPUT_NAME: batch})
    except Exception as exc:
        raise ModelError(f"ONNX Runtime inference failed: {exc}") from exc
    out = np.asarray(result[0], dtype=np.float32)
    if out.ndim != 4 or out.shape[:2] != (1, 1):
        raise ModelError(f"model output has shape {out.shape}, expected (1, 1, h, w)")
    small: F32 = out[0, 0]
    return small


def postprocess(reliability_small: F32, height: int, width: int) -> F32:
    """Bilinear upsampling of the (h, w) network output to the depth resolution, clipped to [0, 1]."""
    r = resize_bilinear(reliability_small, height, width)
    return np.clip(r, 0.0, 1.0).astype(np.float32, copy=False)


def choose_providers(requested: list[str] | None) -> list[str]:
    """Requested providers, or TensorRT / CUDA when this onnxruntime has them, and always CPU last."""
    import onnxruntime as ort

    available = ort.get_available_providers()
    if requested is not None:
        missing = [p for p in requested if p not in available]
        if missing:
            raise ModelError(f"ONNX Runtime providers {missing} are not available (have {available})")
        return list(requested)
    return [p for p in GPU_PROVIDERS if p in available] + ["CPUExecutionProvider"]


class ReliabilityEstimator:
    """Per-pixel depth reliability R in [0, 1] from RGB-D frames with the shipped (or a given) DRM-Net."""

    def __init__(
        self,
        model_path: Path | None = None,
        threads: int = 2,
        providers: list[str] | None = None,
        spin: bool = False,
    ):
        """``spin``: let ORT's intra-op threads busy-wait between ops (its default). Off by default:
        on a 2-core host shared with the fusion service, spinning threads steal the other core, and it
        gains next to nothing when that core is free (docs/design.md section 6; ``glareguard bench
        reliability`` times both, docs/bench/reliability.json)."""
        if threads < 1:
            raise InputError(f"threads must be >= 1, got {threads}")
        self.model_path = Path(model_path) if model_path is not None else DEFAULT_MODEL_PATH
        self.threads = threads
        self.requested_providers = providers
        self.spin = spin
        self._session: Any = None
        self._meta: ModelMetadata | None = None
        self._sha256: str | None = None

    def setup(self) -> None:
        """Load and validate the model once; ``ModelError`` naming the file if anything is wrong."""
        import onnxruntime as ort

        path = self.model_path
        check_model_file(path)
        meta = read_metadata(path)
        opts = ort.SessionOptions()
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        opts.intra_op_num_threads = self.threads
        opts.inter_op_num_threads = 1
        opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        opts.log_severity_level = 3
        if not self.spin:
            opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
        try:
            session = ort.InferenceSession(
                str(path), opts, providers=choose_providers(self.requested_providers)
            )
        except ModelError:
            raise
        except Exception as exc:
            raise ModelError(
                f"model file {path} is not a loadable ONNX model (truncated or corrupt?): {exc}"
            ) from exc
        inputs = [(i.name, list(i.shape)) for i in session.get_inputs()]
        outputs = [(o.name, list(o.shape)) for o in session.get_outputs()]
        if meta is None:
            shape = inputs[0][1] if inputs else []
            if len(shape) != 4 or not all(isinstance(s, int) for s in shape):
                raise ModelError(f"model file {path}: input shape {shape} is not a static (1, C, H, W)")
            if shape[1] not in (4, 5):
                raise ModelError(f"model file {path}: input has {shape[1]} channels, expected 4 or 5")
            meta = ModelMetadata(
                model_id=path.stem, in_channels=shape[1], input_height=shape[2], input_width=shape[3]
            )
        check_io(path, inputs, outputs, meta)
        if inputs[0][0] != INPUT_NAME or outputs[0][0] != OUTPUT_NAME:
            raise ModelError(
                f"model file {path}: tensors are named {inputs[0][0]!r} -> {outputs[0][0]!r}, "
                f"expected {INPUT_NAME!r} -> {OUTPUT_NAME!r}"
            )
        self._session, self._meta = session, meta
        # which bytes run, not only which name: a retrained model keeps its file name and model_id
        self._sha256 = file_sha256(path)

    @property
    def metadata(self) -> ModelMetadata:
        if self._meta is None:
            raise ModelError("ReliabilityEstimator.setup() was not called")
        return self._meta

    @property
    def model_id(self) -> str:
        return self.metadata.model_id

    @property
    def tau_r(self) -> float:
        return self.metadata.tau_r

    @property
    def model_sha256(self) -> str:
        """SHA-256 (hex) of the ONNX file that ``setup`` loaded."""
        if self._sha256 is None:
            raise ModelError("ReliabilityEstimator.setup() was not called")
        return self._sha256

    @property
    def providers(self) -> list[str]:
        return list(self._session.get_providers()) if self._session is not None else []

    def predict(
        self, rgb: npt.NDArray[np.uint8] | None, depth_m: F32, prev_depth_m: F32 | None = None
    ) -> F32:
        """Reliability (H, W) float32 in [0, 1] at the depth resolution."""
        if self._session is None:
            self.setup()
        batch = preprocess(rgb, depth_m, prev_depth_m, self.metadata)
        small = infer(self._session, batch)
        return postprocess(small, depth_m.shape[0], depth_m.shape[1])

    def predict_units(
        self,
        rgb: npt.NDArray[np.uint8] | None,
        depth_units: npt.NDArray[np.uint16],
        depth_scale: float,
        prev_units: npt.NDArray[np.uint16] | None = None,
    ) -> F32:
        """``predict`` on uint16 depth in ``1 / depth_scale`` metres (as frames come off the wire)."""
        if self._session is None:
            self.setup()
        batch = preprocess_units(rgb, depth_units, prev_units, depth_scale, self.metadata)
        small = infer(self._session, batch)
        return postprocess(small, depth_units.shape[0], depth_units.shape[1])

    def predict_wire(
        self,
        rgb: npt.NDArray[np.uint8] | None,
        depth: npt.NDArray[np.uint16] | F32,
        depth_scale: float,
        prev: npt.NDArray[np.uint16] | F32 | None = None,
        bits: Literal[8, 16] = 8,
    ) -> npt.NDArray[np.uint8] | npt.NDArray[np.uint16]:
        """The service's path: depth as ``RgbdFrame`` carries it (uint16 in ``1 / depth_scale`` metres,
        or float32 metres, validated), R as ``ReliabilityMap`` carries it (``bits``-bit, value for value
        ``ReliabilityMap.quantise(predict(...))``). ``prev`` must have ``depth``'s dtype or be None."""
        if self._session is None:
            self.setup()
        if prev is not None and prev.dtype != depth.dtype:
            raise InputError(f"previous depth is {prev.dtype}, depth is {depth.dtype}")
        if depth.dtype == np.uint16:
            batch = preprocess_units(rgb, depth, prev, depth_scale, self.metadata)  # type: ignore[arg-type]
        else:
            batch = preprocess(rgb, depth, prev, self.metadata)  # type: ignore[arg-type]
        small = infer(self._session, batch)
        return upsample_quantised(small, depth.shape[0], depth.shape[1], bits)  # type: ignore[return-value]
