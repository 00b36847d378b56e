"""preprocess / infer / postprocess as pure functions, and the ORT estimator on a tiny model."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from glareguard.errors import InputError, ModelError
from glareguard.services.reliability.estimator import ReliabilityEstimator, infer, postprocess, preprocess
from glareguard.services.reliability.model_file import ModelMetadata

from .conftest import make_model

META = ModelMetadata(in_channels=5, input_height=2, input_width=2, depth_norm_m=5.0, depth_clip_m=10.0)


def test_preprocess_channels_by_hand() -> None:
    rgb = np.zeros((2, 2, 3), dtype=np.uint8)
    rgb[..., 0] = 255
    rgb[0, 0, 1] = 51
    depth = np.array([[1.0, 0.0], [12.0, 2.5]], dtype=np.float32)
    prev = np.array([[1.5, 2.0], [0.0, 2.0]], dtype=np.float32)
    x = preprocess(rgb, depth, prev, META)
    assert x.shape == (1, 5, 2, 2) and x.dtype == np.float32
    np.testing.assert_allclose(x[0, 0], 1.0)
    assert x[0, 1, 0, 0] == pytest.approx(0.2)
    np.testing.assert_allclose(x[0, 3], [[0.2, 0.0], [2.0, 0.5]])  # 12 m clipped to 10 m, / 5 m
    # |D - D_prev| / 5 where both valid, else 0 (hole now, hole before)
    np.testing.assert_allclose(x[0, 4], [[0.1, 0.0], [0.0, 0.1]], atol=1e-7)


def test_preprocess_without_rgb_or_previous_frame() -> None:
    depth = np.full((4, 4), 2.0, dtype=np.float32)
    x = preprocess(None, depth, None, META)
    assert np.all(x[0, :3] == 0) and np.all(x[0, 4] == 0)
    np.testing.assert_allclose(x[0, 3], 0.4)


def test_preprocess_rgbd_only_model_has_four_channels() -> None:
    meta = META.model_copy(update={"in_channels": 4})
    x = preprocess(None, np.ones((2, 2), np.float32), np.ones((2, 2), np.float32), meta)
    assert x.shape == (1, 4, 2, 2)


@pytest.mark.parametrize(
    ("rgb", "depth", "prev"),
    [
        (None, np.full((2, 2), np.nan, np.float32), None),
        (None, -np.ones((2, 2), np.float32), None),
        (None, np.ones((2, 2, 1), np.float32), None),
        (None, np.ones((2, 2), np.uint16), None),
        (np.zeros((2, 2, 3), np.float32), np.ones((2, 2), np.float32), None),
        (np.zeros((2, 2), np.uint8), np.ones((2, 2), np.float32), None),
        (None, np.ones((2, 2), np.float32), np.ones((3, 3), np.float32)),
        (None, np.ones((2, 2), np.float32), np.full((2, 2), np.inf, np.float32)),
    ],
)
def test_preprocess_rejects_bad_input(rgb: Any, depth: Any, prev: Any) -> None:
    with pytest.raises(InputError):
        preprocess(rgb, depth, prev, META)


class FakeSession:
    def __init__(self, out: np.ndarray) -> None:
        self.out = out
        self.seen: dict[str, Any] = {}

    def run(self, output_names: list[str] | None, input_feed: dict[str, Any]) -> list[Any]:
        self.seen = {"names": output_names, **input_feed}
        return [self.out]


def test_infer_with_fake_session() -> None:
    sess = FakeSession(np.full((1, 1, 2, 2), 0.25, np.float32))
    batch = np.zeros((1, 5, 2, 2), np.float32)
    out = infer(sess, batch)
    assert out.shape == (2, 2) and sess.seen["names"] == ["reliability"] and sess.seen["input"] is batch


def test_infer_rejects_wrong_output() -> None:
    with pytest.raises(ModelError):
        infer(FakeSession(np.zeros((2, 2), np.float32)), np.zeros((1, 5, 2, 2), np.float32))


def test_postprocess_upsamples_and_clips() -> None:
    small = np.array([[0.0, 1.2]], dtype=np.float32)
    out = postprocess(small, 2, 4)
    assert out.shape == (2, 4) and out.dtype == np.float32
    np.testing.assert_allclose(out[0], [0.0, 0.3, 0.9, 1.0])


def test_estimator_end_to_end(tiny_model: Path) -> None:
    est = ReliabilityEstimator(tiny_model, threads=1)
    est.setup()
    assert est.model_id == "tiny" and est.tau_r == 0.4
    assert est.providers == ["CPUExecutionProvider"]
    depth = np.full((48, 64), 2.5, dtype=np.float32)
    rgb = np.zeros((24, 32, 3), dtype=np.uint8)  # another resolution than depth
    r = est.predict(rgb, depth, None)
    # mean of channels (0, 0, 0, 0.5, 0) = 0.1 -> sigmoid(0.1)
    assert r.shape == (48, 64) and r.dtype == np.float32
    np.testing.assert_allclose(r, 1 / (1 + np.exp(-0.1)), rtol=1e-5)


def test_missing_model_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.onnx"
    with pytest.raises(ModelError, match="nope.onnx.*does not exist"):
        ReliabilityEstimator(path).setup()


def test_truncated_model_names_the_file(tmp_path: Path, tiny_model: Path) -> None:
    path = tmp_path / "cut.onnx"
    path.write_bytes(tiny_model.read_bytes()[:100])
    with pytest.raises(ModelError, match="cut.onnx"):
        ReliabilityEstimator(path).setup()
    path.write_bytes(b"x" * 10)
    with pytest.raises(ModelError, match="truncated"):
        ReliabilityEstimator(path).setup()


def test_wrong_shape_model_names_the_file(tmp_path: Path) -> None:
    path = make_model(tmp_path / "three.onnx", channels=3)
    with pytest.raises(ModelError, match=r"three.onnx.*3 channels"):
        ReliabilityEstimator(path).setup()
    path = make_model(
        tmp_path / "meta.onnx", metadata={"in_channels": 5, "input_height": 240, "input_width": 320}
    )
    with pytest.raises(ModelError, match=r"meta.onnx: input 'input' has shape \[1, 5, 16, 32\]"):
        ReliabilityEstimator(path).setup()


def test_model_without_metadata_uses_graph_shape(tmp_path: Path) -> None:
    path = make_model(tmp_path / "bare.onnx", channels=4, height=16, width=16)
    est = ReliabilityEstimator(path, threads=1)
    est.setup()
    assert est.metadata.in_channels == 4 and est.metadata.input_height == 16 and est.tau_r == 0.3


def test_bad_metadata_file(tmp_path: Path) -> None:
    path = make_model(tmp_path / "m.onnx")
    path.with_suffix(".json").write_text("{not json", encoding="utf-8")
    with pytest.raises(ModelError, match="m.json"):
        ReliabilityEstimator(path).setup()


def test_spinning_threads_option(tiny_model: Path) -> None:
    est = ReliabilityEstimator(tiny_model, threads=2, spin=True)
    r = est.predict(None, np.full((16, 32), 2.5, np.float32))
    np.testing.assert_allclose(r, 1 / (1 + np.exp(-0.1)), rtol=1e-5)


def test_unavailable_provider_and_bad_threads(tiny_model: Path) -> None:
    with pytest.raises(ModelError, match="not available"):
        ReliabilityEstimator(tiny_model, providers=["NoSuchExecutionProvider"]).setup()
    with pytest.raises(InputError):
        ReliabilityEstimator(tiny_model, threads=0)
