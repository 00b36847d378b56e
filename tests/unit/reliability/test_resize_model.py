"""A model re-declared at another input resolution: same weights, new shapes, metrics re-measured."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from glareguard.errors import InputError, ModelError
from glareguard.services.reliability.estimator import ReliabilityEstimator
from glareguard.services.reliability.model_file import (
    DEFAULT_MODEL_PATH,
    SHIPPED_MODELS,
    read_metadata,
    shipped_model_path,
)
from glareguard.services.reliability.node_settings import ReliabilityServiceSettings
from glareguard.training.resize_model import resize_model


def test_resized_model_runs_at_its_new_input(tmp_path: Path) -> None:
    out = resize_model(DEFAULT_MODEL_PATH, tmp_path / "small.onnx", 64, 96)
    meta = read_metadata(out)
    assert meta is not None and (meta.input_height, meta.input_width) == (64, 96)
    assert meta.model_id == "drm_net_64x96" and meta.metrics == {}
    full = read_metadata(DEFAULT_MODEL_PATH)
    assert full is not None and meta.gflops is not None and full.gflops is not None
    assert meta.gflops < full.gflops * (64 * 96) / (240 * 320) * 1.01
    est = ReliabilityEstimator(out, threads=1)
    rng = np.random.default_rng(1)
    depth = rng.uniform(0.5, 5.0, (120, 212)).astype(np.float32)
    r = est.predict(rng.integers(0, 256, (120, 212, 3), dtype=np.uint8), depth, depth)
    assert r.shape == (120, 212) and float(r.min()) >= 0.0 and float(r.max()) <= 1.0


@pytest.mark.parametrize(("h", "w"), [(120, 160), (128, 200), (0, 224), (-16, 32)])
def test_sides_must_be_multiples_of_16(tmp_path: Path, h: int, w: int) -> None:
    with pytest.raises(InputError, match="multiples of 16"):
        resize_model(DEFAULT_MODEL_PATH, tmp_path / "x.onnx", h, w)


def test_a_model_without_metadata_is_refused(tmp_path: Path) -> None:
    bare = tmp_path / "bare.onnx"
    bare.write_bytes(DEFAULT_MODEL_PATH.read_bytes())
    with pytest.raises(ModelError, match="metadata"):
        resize_model(bare, tmp_path / "x.onnx", 64, 64)


def test_every_shipped_model_is_there_with_measured_figures() -> None:
    for name in SHIPPED_MODELS:
        meta = read_metadata(shipped_model_path(name))
        assert meta is not None and meta.model_id == name
        assert {"test_auprc", "real_auprc", "written_by"} <= set(meta.metrics)
    fast = read_metadata(shipped_model_path("drm_net_fast"))
    assert fast is not None and (fast.input_height, fast.input_width) == (128, 224)
    with pytest.raises(ModelError, match="no shipped model"):
        shipped_model_path("drm_net_huge")


def test_service_settings_pick_a_shipped_model_or_a_path(tmp_path: Path) -> None:
    assert ReliabilityServiceSettings().resolved_model_path() == DEFAULT_MODEL_PATH
    fast = ReliabilityServiceSettings(model="drm_net_fast").resolved_model_path()
    assert fast == shipped_model_path("drm_net_fast") and fast.is_file()
    own = tmp_path / "own.onnx"
    assert ReliabilityServiceSettings(model="drm_net_fast", model_path=own).resolved_model_path() == own
