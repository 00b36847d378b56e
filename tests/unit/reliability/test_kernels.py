"""The reliability service's compiled array passes give the numpy recipes' values exactly."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest

from glareguard.errors import InputError
from glareguard.schemas.messages import Header, ReliabilityMap
from glareguard.services.reliability.estimator import (
    ReliabilityEstimator,
    postprocess,
    preprocess,
    preprocess_numpy,
    preprocess_units,
)
from glareguard.services.reliability.kernels import upsample_quantised
from glareguard.services.reliability.model_file import ModelMetadata

from .conftest import make_model

META5 = ModelMetadata(in_channels=5, input_height=24, input_width=32, depth_norm_m=5.0, depth_clip_m=10.0)
META4 = ModelMetadata(in_channels=4, input_height=16, input_width=16, depth_norm_m=5.0, depth_clip_m=10.0)


def _units(rng: np.random.Generator, shape: tuple[int, int]) -> npt.NDArray[np.uint16]:
    u = rng.integers(0, 12_000, shape).astype(np.uint16)  # past the 10 m clip too
    u[rng.random(shape) < 0.2] = 0
    return u


def _metres(units: npt.NDArray[np.uint16], scale: float) -> npt.NDArray[np.float32]:
    out = units.astype(np.float32)  # as RgbdFrame.depth_m converts
    out *= np.float32(1.0 / scale)
    return out


@pytest.mark.parametrize("meta", [META5, META4], ids=["5ch", "4ch"])
@pytest.mark.parametrize("rgb_shape", [(48, 85, 3), (90, 160, 3), None], ids=["same", "other", "none"])
@pytest.mark.parametrize("with_prev", [True, False])
def test_preprocess_kernel_is_the_numpy_recipe(
    meta: ModelMetadata, rgb_shape: tuple[int, int, int] | None, with_prev: bool
) -> None:
    rng = np.random.default_rng(3)
    units, prev_units = _units(rng, (48, 85)), _units(rng, (48, 85))
    depth, prev = _metres(units, 1000.0), _metres(prev_units, 1000.0)
    rgb = None if rgb_shape is None else rng.integers(0, 256, rgb_shape, dtype=np.uint8)
    p, pu = (prev, prev_units) if with_prev else (None, None)
    want = preprocess_numpy(rgb, depth, p, meta)
    assert np.array_equal(preprocess(rgb, depth, p, meta), want)
    assert np.array_equal(preprocess_units(rgb, units, pu, 1000.0, meta), want)


def test_preprocess_kernel_reads_read_only_wire_arrays() -> None:
    rng = np.random.default_rng(4)
    units = _units(rng, (48, 85))
    rgb = rng.integers(0, 256, (48, 85, 3), dtype=np.uint8)
    for a in (units, rgb):
        a.flags.writeable = False
    got = preprocess_units(rgb, units, units, 256.0, META5)
    assert np.array_equal(got, preprocess_numpy(rgb, _metres(units, 256.0), _metres(units, 256.0), META5))


@pytest.mark.parametrize(
    ("depth", "prev", "scale"),
    [
        (np.zeros((4, 4, 1), np.uint16), None, 1000.0),  # not (H, W)
        (np.zeros((4, 4), np.int32), None, 1000.0),  # not uint16
        (np.zeros((4, 4), np.uint16), np.zeros((4, 5), np.uint16), 1000.0),  # shapes differ
        (np.zeros((4, 4), np.uint16), None, 0.0),  # no scale
        (np.zeros((4, 4), np.uint16), None, float("nan")),
    ],
)
def test_preprocess_units_rejects_bad_input(
    depth: npt.NDArray[np.generic], prev: npt.NDArray[np.uint16] | None, scale: float
) -> None:
    with pytest.raises(InputError):
        preprocess_units(None, depth, prev, scale, META5)  # type: ignore[arg-type]


@pytest.mark.parametrize("bits", [8, 16])
@pytest.mark.parametrize("out_hw", [(48, 85), (24, 32), (7, 5)])
def test_upsample_quantised_is_postprocess_then_quantise(bits: int, out_hw: tuple[int, int]) -> None:
    rng = np.random.default_rng(5)
    small = (rng.random((24, 32), dtype=np.float32) * 1.4 - 0.2).astype(np.float32)  # outside [0, 1] too
    small[3, 4] = np.nan
    small[0, :4] = [0.0, 1.0, 0.5 / 255, 254.5 / 255]  # rounding edges
    header = Header(robot_id="r", seq=0, stamp_ns=0)
    want = ReliabilityMap.quantise(header, postprocess(small, *out_hw), "m", 0.5, bits=bits)  # type: ignore[arg-type]
    got = upsample_quantised(small, *out_hw, bits=bits)
    assert got.dtype == want.reliability.dtype and np.array_equal(got, want.reliability)


@pytest.mark.parametrize(
    ("small", "bits"), [(np.zeros((2, 2, 1), np.float32), 8), (np.zeros((2, 2), np.float32), 12)]
)
def test_upsample_quantised_rejects_bad_input(small: npt.NDArray[np.float32], bits: int) -> None:
    with pytest.raises(ValueError, match="upsample|bits"):
        upsample_quantised(small, 4, 4, bits=bits)


def test_predict_wire_equals_predict_then_quantise(tmp_path: Path) -> None:
    """The service's uint16-in, uint8-out path against the float API on a real ONNX Runtime session."""
    path = make_model(tmp_path / "m.onnx", channels=5, height=16, width=32)
    est = ReliabilityEstimator(path, threads=1)
    est.setup()
    rng = np.random.default_rng(6)
    units, prev_units = _units(rng, (40, 70)), _units(rng, (40, 70))
    rgb = rng.integers(0, 256, (40, 70, 3), dtype=np.uint8)
    header = Header(robot_id="r", seq=0, stamp_ns=0)
    depth, prev = _metres(units, 1000.0), _metres(prev_units, 1000.0)
    want = ReliabilityMap.quantise(header, est.predict(rgb, depth, prev), "m", 0.5).reliability
    assert np.array_equal(est.predict_wire(rgb, units, 1000.0, prev_units), want)
    assert np.array_equal(est.predict_wire(rgb, depth, 1000.0, prev), want)  # float32 wire depth
    with pytest.raises(InputError, match="dtype|previous"):
        est.predict_wire(rgb, units, 1000.0, prev)
    with pytest.raises(InputError, match="NaN"):
        est.predict_wire(rgb, np.full((40, 70), np.nan, np.float32), 1000.0)
