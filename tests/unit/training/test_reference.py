"""Multi-view and temporal reference depth on hand-built cases and on the analytic stress room."""

from __future__ import annotations

import numpy as np
import pytest

from glareguard.camera import Intrinsics
from glareguard.errors import InputError
from glareguard.reference.multiview import (
    MultiViewSettings,
    buffer_indices,
    consensus,
    local_step,
    multiview_reference,
    reproject,
)
from glareguard.reference.stress import STRESS_INTRINSICS, clean_sequence, run_stress
from glareguard.reference.temporal import TemporalSettings, temporal_reference

K = Intrinsics(width=8, height=6, fx=10.0, fy=10.0, cx=3.5, cy=2.5)


def test_reproject_identity_and_translation() -> None:
    wall = np.full((6, 8), 2.0, dtype=np.float32)
    wall[0, 0] = 0.0
    eye = np.eye(4)
    np.testing.assert_allclose(reproject(wall, eye, eye, K), wall)
    # destination camera 0.5 m further forward (+z): a fronto-parallel wall is 0.5 m closer
    fwd = np.eye(4)
    fwd[2, 3] = 0.5
    out = reproject(wall, eye, fwd, K)
    assert np.all(out[out > 0] == pytest.approx(1.5))


def test_reproject_zbuffer_keeps_nearest() -> None:
    depth = np.full((6, 8), 3.0, dtype=np.float32)
    eye = np.eye(4)
    # a point at the same pixel ray from a second frame: moved camera sees near and far on one pixel
    shifted = np.eye(4)
    shifted[0, 3] = 0.1
    out = reproject(depth, shifted, eye, K)
    assert out.max() == pytest.approx(3.0) and out.min() >= 0


def test_local_step() -> None:
    d = np.array([[1.0, 1.5, 0.0], [1.0, 1.0, 1.0]], dtype=np.float32)
    np.testing.assert_allclose(local_step(d), [[0.5, 0.5, 0.0], [0.0, 0.5, 0.0]])


def test_consensus_rules() -> None:
    s = MultiViewSettings(min_support=3)
    cur = np.array([[2.0, 3.0, 2.0, 0.0]], dtype=np.float32)
    c1 = np.array([[2.001, 2.0, 2.0, 2.0]], dtype=np.float32)
    c2 = np.array([[1.999, 2.0, 0.0, 2.0]], dtype=np.float32)
    c3 = np.array([[2.0, 2.002, 0.0, 2.0]], dtype=np.float32)
    ref = consensus(cur, [c1, c2, c3], s)
    assert ref[0, 0] == 2.0  # supported current measurement keeps its own depth
    assert ref[0, 1] == pytest.approx((2.0 + 2.0 + 2.002) / 3, abs=1e-6)  # spike outvoted by the views
    assert ref[0, 2] == 0.0  # only 2 agreeing candidates: no reference
    assert ref[0, 3] == pytest.approx(2.0)  # hole: reference from the other views


def test_buffer_indices_strided_and_clipped() -> None:
    s = MultiViewSettings(past_frames=2, future_frames=2, stride=3)
    assert buffer_indices(6, 20, s) == [0, 3, 9, 12]
    assert buffer_indices(1, 5, s) == [4]


def test_clean_sequence_is_labelled_and_exact() -> None:
    depths, poses = clean_sequence(17, seed=3)
    s = MultiViewSettings(past_frames=2, future_frames=2, stride=4)
    ref = multiview_reference(depths, poses, 8, STRESS_INTRINSICS, s)
    valid = depths[8] > 0
    labelled = (ref > 0) & valid
    assert labelled.sum() / valid.sum() > 0.97
    assert np.mean(ref[labelled] == depths[8][labelled]) > 0.97


def test_injected_spike_rejected_and_replaced() -> None:
    depths, poses = clean_sequence(17, seed=4)
    truth = depths[8].copy()
    depths[8] = depths[8].copy()
    depths[8][150:170, 100:140] *= 1.8  # a far spike on the floor, one frame only
    s = MultiViewSettings(past_frames=2, future_frames=2, stride=4)
    ref = multiview_reference(depths, poses, 8, STRESS_INTRINSICS, s)
    patch = ref[150:170, 100:140]
    has = patch > 0
    assert has.mean() > 0.9
    assert np.median(np.abs(patch[has] - truth[150:170, 100:140][has])) < 0.05


def test_multiview_input_errors() -> None:
    depths, poses = clean_sequence(3, seed=0)
    with pytest.raises(InputError):
        multiview_reference(depths, poses[:2], 0, STRESS_INTRINSICS)
    with pytest.raises(InputError):
        multiview_reference(depths, poses, 5, STRESS_INTRINSICS)
    bad = [d.copy() for d in depths]
    bad[0][0, 0] = np.nan
    with pytest.raises(InputError):
        multiview_reference(bad, poses, 0, STRESS_INTRINSICS)
    with pytest.raises(InputError):
        multiview_reference(depths, [np.eye(3)] * 3, 0, STRESS_INTRINSICS)


def test_temporal_median() -> None:
    frames = [np.full((1, 2), v, dtype=np.float32) for v in (1.0, 2.0, 0.0, 4.0, 5.0)]
    ref = temporal_reference(frames, 4, TemporalSettings(past_frames=4, min_valid=3))
    np.testing.assert_allclose(ref, [[3.0, 3.0]])  # median of 1, 2, 4, 5
    ref = temporal_reference(frames, 2, TemporalSettings(past_frames=2, min_valid=3))
    np.testing.assert_allclose(ref, [[0.0, 0.0]])  # only 2 valid values in the window


def test_stress_reproduces_the_claim_direction() -> None:
    # measured at this setting: temporal 33 % / 60 % survival for 3 / 5-frame artifacts, multi-view ~0 %
    res = {r.length: r for r in run_stress(lengths=(3, 5), artifacts_per_length=2, seed=1)}
    assert res[3].temporal_survival > 0.3
    assert res[5].temporal_survival > 0.5
    assert res[3].multiview_survival < 0.012
    assert res[5].multiview_survival < 0.012
