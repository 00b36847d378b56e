"""DRM-Net latency at 320x240: ONNX Runtime CPU (1 and 2 threads), CUDA when present, PyTorch eager;
then the reliability service's whole per-frame work at 848x480 for both shipped models (``frame_cases``).

One ``run_benchmark`` call measures every configuration on the same input in the same process, so the
figures are comparable with each other; across runs on a shared host they are not (docs/design.md
section 6).
Times are per ``session.run`` (network only, no pre/post-processing) after warm-up. ONNX Runtime cases
run with thread spinning off, as ``ReliabilityEstimator`` does, plus one 2-thread case with ORT's
default spinning; the JSON records the 1-minute load average, since other processes change the figures.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from glareguard.bench.host import host_facts
from glareguard.services.reliability.model_file import (
    DEFAULT_MODEL_PATH,
    INPUT_NAME,
    OUTPUT_NAME,
    read_metadata,
)


def _time(fn: Callable[[], object], runs: int, warmup: int) -> dict[str, Any]:
    for _ in range(warmup):
        fn()
    samples = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        samples.append((time.perf_counter() - t0) * 1e3)
    arr = np.asarray(samples)
    return {
        "median_ms": float(np.median(arr)),
        "p99_ms": float(np.percentile(arr, 99)),
        "mean_ms": float(arr.mean()),
        "min_ms": float(arr.min()),
        "runs": runs,
    }


def _ort_case(
    model: Path, x: np.ndarray, provider: str, threads: int, runs: int, warmup: int, spin: bool = False
) -> dict[str, Any]:
    import onnxruntime as ort

    opts = ort.SessionOptions()
    if not spin:
        opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
    opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    opts.intra_op_num_threads = threads
    opts.inter_op_num_threads = 1
    opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    sess = ort.InferenceSession(str(model), opts, providers=[provider])
    res = _time(lambda: sess.run([OUTPUT_NAME], {INPUT_NAME: x}), runs, warmup)
    res.update({"backend": "onnxruntime", "provider": provider, "threads": threads, "spin": spin})
    return res


def _torch_case(
    in_channels: int, x: np.ndarray, threads: int, runs: int, warmup: int
) -> dict[str, Any] | None:
    try:
        import torch

        from glareguard.training.model import DRMNet
    except ImportError:
        return None
    torch.set_num_threads(threads)
    model = DRMNet(in_channels).eval()
    xt = torch.from_numpy(x)

    def run() -> None:
        with torch.no_grad():
            model(xt)

    res = _time(run, runs, warmup)
    res.update(
        {"backend": "pytorch-eager", "provider": "cpu", "threads": threads, "torch": str(torch.__version__)}
    )
    return res


def _frame_case(model: Path, threads: int, path: str, runs: int, warmup: int) -> dict[str, Any]:
    """One 848x480 frame through the service's whole per-frame work: wall and CPU time per frame.

    ``path`` "wire": ``ReliabilityEstimator.predict_wire`` (uint16 depth in, uint8 map out, the
    compiled passes); "numpy": the numpy recipe it replaced (float depth, ``preprocess_numpy``, infer,
    ``postprocess``, then the uint8 quantisation), on the same frame and model.
    """
    from glareguard.services.reliability.estimator import (
        ReliabilityEstimator,
        infer,
        postprocess,
        preprocess_numpy,
    )

    rng = np.random.default_rng(1)
    units = rng.integers(300, 6000, (480, 848)).astype(np.uint16)
    units[rng.random(units.shape) < 0.1] = 0
    prev = units.copy()
    rgb = rng.integers(0, 256, (480, 848, 3), dtype=np.uint8)
    for arr in (units, prev, rgb):
        arr.flags.writeable = False  # as decoded from the wire
    est = ReliabilityEstimator(model, threads=threads)
    est.setup()
    meta = est.metadata

    def wire() -> None:
        est.predict_wire(rgb, units, 1000.0, prev)

    def numpy_path() -> None:
        d = units.astype(np.float32) * np.float32(1e-3)
        p = prev.astype(np.float32) * np.float32(1e-3)
        r = postprocess(infer(est._session, preprocess_numpy(rgb, d, p, meta)), 480, 848)
        np.clip(r * np.float32(255.0) + np.float32(0.5), 0.0, 255.5).astype(np.uint8)

    fn = wire if path == "wire" else numpy_path
    for _ in range(warmup):
        fn()
    cpu0 = time.process_time()
    res = _time(fn, runs, 0)
    res["cpu_ms_per_frame"] = (time.process_time() - cpu0) / runs * 1e3
    res.update({"model": meta.model_id, "input_hw": [meta.input_height, meta.input_width]})
    res.update({"path": path, "threads": threads, "frame_hw": [480, 848]})
    return res


def frame_benchmark(runs: int = 100, warmup: int = 10) -> list[dict[str, Any]]:
    """The per-frame cases of both shipped models (and the numpy path of drm_net), 1 and 2 threads,
    interleaved model by model in one process so that they compare."""
    from glareguard.services.reliability.model_file import shipped_model_path

    cases = []
    for threads in (1, 2):
        cases.append(_frame_case(shipped_model_path("drm_net"), threads, "numpy", runs, warmup))
        for name in ("drm_net", "drm_net_fast"):
            cases.append(_frame_case(shipped_model_path(name), threads, "wire", runs, warmup))
    return cases


def run_benchmark(model: Path | None = None, runs: int = 200, warmup: int = 20) -> dict[str, Any]:
    """Measure every available configuration; returns the JSON-ready result."""
    import onnxruntime as ort

    path = model or DEFAULT_MODEL_PATH
    meta = read_metadata(path)
    c, h, w = (meta.in_channels, meta.input_height, meta.input_width) if meta else (5, 240, 320)
    x = np.random.default_rng(0).random((1, c, h, w), dtype=np.float32)
    cases: list[dict[str, Any]] = []
    for threads in (1, 2):
        cases.append(_ort_case(path, x, "CPUExecutionProvider", threads, runs, warmup))
    # ORT's default busy-waiting threads, for comparison (the estimator turns spinning off)
    cases.append(_ort_case(path, x, "CPUExecutionProvider", 2, runs, warmup, spin=True))
    if "CUDAExecutionProvider" in ort.get_available_providers():
        cases.append(_ort_case(path, x, "CUDAExecutionProvider", 1, runs, warmup))
    skipped = []
    torch_res = _torch_case(c, x, 2, max(20, runs // 4), 5)
    if torch_res is None:
        skipped.append("pytorch-eager (torch not installed)")
    else:
        cases.append(torch_res)
    return {
        "model": str(path),
        "input_shape": [1, c, h, w],
        "onnxruntime": ort.__version__,
        "machine": {**host_facts(), "load_average_1m": os.getloadavg()[0], "cpus": os.cpu_count()},
        "goal_median_ms_2_threads": 6.0,
        "cases": cases,
        "frame_cases": frame_benchmark(max(20, runs // 2), 10),
        "skipped": skipped,
    }
