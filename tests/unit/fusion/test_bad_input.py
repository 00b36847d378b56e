"""Every bad input raises InputError with a clear message and leaves the engine state exactly as it was."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from glareguard.errors import InputError
from glareguard.services.fusion.engine import METHODS, CostmapEngine
from glareguard.services.fusion.filters import TemporalRejection

from .helpers import TINY, level_pose, small_settings

GOOD_POSE = level_pose(0.05, 0.05, 1.0)


def _wall() -> np.ndarray:
    d = np.full(TINY.shape, 2.0, np.float32)
    d[8:] = 0.0
    return d


def _primed(method: str) -> CostmapEngine:
    eng = CostmapEngine(small_settings(), TINY, method=method)
    rel = np.full(TINY.shape, 0.9, np.float32)
    for _ in range(5):
        eng.update(_wall(), GOOD_POSE, rel)
    return eng


def _state(eng: CostmapEngine) -> dict[str, Any]:
    out: dict[str, Any] = {name: arr.copy() for name, arr in eng.grid.layers.items()}
    out["origin"] = (eng.grid.origin_ix, eng.grid.origin_iy)
    out["accepted"] = eng.last_accepted_depth_m.copy()
    out["costs"] = eng._costs.copy()
    if isinstance(eng.filter, TemporalRejection):
        out["temporal_last"] = eng.filter.filter.last.copy()
        out["temporal_hist"] = eng.filter.filter.history.copy()
    out["degraded"] = (eng._degraded.smoothed, eng._degraded.degraded)
    out["frame"] = eng.frame_index
    return out


def _assert_same(a: dict[str, Any], b: dict[str, Any]) -> None:
    assert a.keys() == b.keys()
    for k in a:
        if isinstance(a[k], np.ndarray):
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)
        else:
            assert a[k] == b[k], k


def _bad_depth(kind: str) -> np.ndarray:
    d = _wall()
    if kind == "nan":
        d[3, 4] = np.nan
    elif kind == "inf":
        d[3, 4] = np.inf
    elif kind == "negative":
        d[3, 4] = -1.0
    elif kind == "shape":
        d = np.zeros((12, 15), np.float32)
    elif kind == "dtype":
        d = d.astype(np.uint16)
    elif kind == "ndim":
        d = np.zeros((12, 16, 1), np.float32)
    return d


DEPTH_CASES = [
    ("nan", "NaN or inf at pixel \\(row 3, col 4\\)"),
    ("inf", "NaN or inf at pixel \\(row 3, col 4\\)"),
    ("negative", "negative"),
    ("shape", "shape \\(12, 15\\).*\\(12, 16\\)"),
    ("dtype", "float"),
    ("ndim", "shape"),
]


def _non_rigid() -> np.ndarray:
    t = GOOD_POSE.copy()
    t[:3, :3] *= 2.0
    return t


def _nan_pose() -> np.ndarray:
    t = GOOD_POSE.copy()
    t[0, 3] = np.nan
    return t


def _bad_last_row() -> np.ndarray:
    t = GOOD_POSE.copy()
    t[3, 0] = 1.0
    return t


POSE_CASES = [
    (_non_rigid(), "not rigid"),
    (_nan_pose(), "NaN or inf"),
    (np.eye(3), "shape \\(4, 4\\)"),
    (_bad_last_row(), "last row"),
    ([[1, 0, 0, 0]] * 4, "numpy array"),
]


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("kind,message", DEPTH_CASES)
def test_bad_depth(method: str, kind: str, message: str) -> None:
    eng = _primed(method)
    before = _state(eng)
    with pytest.raises(InputError, match=message):
        eng.update(_bad_depth(kind), GOOD_POSE, np.ones(TINY.shape, np.float32))
    _assert_same(before, _state(eng))


@pytest.mark.parametrize("method", ["drm_rgf", "baseline_tsdf", "temporal_rejection"])
@pytest.mark.parametrize("pose,message", POSE_CASES)
def test_bad_pose(method: str, pose: Any, message: str) -> None:
    eng = _primed(method)
    before = _state(eng)
    with pytest.raises(InputError, match=message):
        eng.update(_wall(), pose, np.ones(TINY.shape, np.float32))
    _assert_same(before, _state(eng))


def _rel(kind: str) -> Any:
    r: Any = np.full(TINY.shape, 0.9, np.float32)
    if kind == "above":
        r[2, 2] = 1.5
    elif kind == "below":
        r[2, 2] = -0.1
    elif kind == "nan":
        r[2, 2] = np.nan
    elif kind == "shape":
        r = np.ones((6, 8), np.float32)
    elif kind == "dtype":
        r = np.ones(TINY.shape, np.uint8)
    elif kind == "missing":
        r = None
    return r


@pytest.mark.parametrize(
    "kind,message",
    [
        ("above", "1.5, outside \\[0, 1\\] at pixel \\(row 2, col 2\\)"),
        ("below", "outside \\[0, 1\\]"),
        ("nan", "NaN or inf"),
        ("shape", "shape \\(6, 8\\)"),
        ("dtype", "dtype uint8"),
        ("missing", "needs a reliability map"),
    ],
)
def test_bad_reliability(kind: str, message: str) -> None:
    eng = _primed("drm_rgf")
    before = _state(eng)
    with pytest.raises(InputError, match=message):
        eng.update(_wall(), GOOD_POSE, _rel(kind))
    _assert_same(before, _state(eng))


@pytest.mark.parametrize("robot_xy", [(np.nan, 0.0), (1.0,), "xy", (1.0, np.inf)])
def test_bad_robot_xy(robot_xy: Any) -> None:
    eng = _primed("drm_rgf")
    before = _state(eng)
    with pytest.raises(InputError, match="robot_xy_m"):
        eng.update(_wall(), GOOD_POSE, np.ones(TINY.shape, np.float32), robot_xy_m=robot_xy)
    _assert_same(before, _state(eng))


def test_unknown_method_and_backend() -> None:
    with pytest.raises(InputError, match="unknown fusion method"):
        CostmapEngine(small_settings(), TINY, method="magic")
    with pytest.raises(InputError, match="unknown backend"):
        CostmapEngine(small_settings(), TINY, backend="cuda")  # type: ignore[arg-type]


def test_input_error_is_a_value_error() -> None:
    eng = _primed("drm_rgf")
    with pytest.raises(ValueError):
        eng.update(_bad_depth("nan"), GOOD_POSE, np.ones(TINY.shape, np.float32))
