import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from glareguard import metrics
from glareguard.camera import Intrinsics
from glareguard.errors import InputError


def test_depth_stats_hand_computed() -> None:
    ref = np.array([[1.0, 2.0, 4.0, 0.0], [10.0, 12.0, 0.1, 3.0]], np.float32)
    depth = np.array([[1.02, 0.0, 4.5, 2.0], [10.4, 5.0, 0.1, 3.16]], np.float32)
    # Evaluable: ref in [0.17, 10] -> 1.0, 2.0, 4.0, 10.0, 3.0 (5 pixels; 12.0, 0.1 and 0.0 are out).
    # Holes: depth 0 at ref 2.0 -> 1. Valid: 1.02, 4.5, 10.4 (> 10 -> invalid: a hole), 3.16.
    s = metrics.depth_corruption_stats(depth, ref)
    assert s.n_ref == 5
    assert s.n_hole == 2
    assert s.n_valid == 3
    # Spikes: |1.02-1| = 0.02 <= 0.05 no; |4.5-4| = 0.5 > max(0.05, 0.2) yes; |3.16-3| = 0.16 > 0.15 yes.
    assert s.n_spike == 2
    assert s.hole_rate == pytest.approx(2 / 5)
    assert s.spike_rate == pytest.approx(2 / 5)
    assert s.rmse_m == pytest.approx(np.sqrt((0.02**2 + 0.5**2 + 0.16**2) / 3), rel=1e-5)
    assert metrics.hole_rate(depth, ref) == pytest.approx(0.4)
    assert metrics.spike_rate(depth, ref) == pytest.approx(0.4)
    assert metrics.depth_rmse(depth, ref) == pytest.approx(s.rmse_m)


def test_depth_stats_pool_by_addition() -> None:
    ref = np.full((2, 2), 2.0, np.float32)
    a = metrics.depth_corruption_stats(np.zeros((2, 2), np.float32), ref)
    b = metrics.depth_corruption_stats(ref, ref)
    pooled = a + b
    assert pooled.hole_rate == pytest.approx(0.5)
    assert pooled.rmse_m == pytest.approx(0.0)
    assert np.isnan(metrics.EMPTY_DEPTH_STATS.hole_rate)


def test_corrupted_mask() -> None:
    ref = np.array([2.0, 2.0, 2.0, 0.0], np.float32)
    depth = np.array([2.0, 0.0, 2.5, 1.0], np.float32)
    corrupted, evaluable = metrics.corrupted_mask(depth, ref)
    assert evaluable.tolist() == [True, True, True, False]
    assert corrupted.tolist() == [False, True, True, False]


@pytest.mark.parametrize(
    ("depth", "ref"),
    [
        (np.zeros((2, 2)), np.zeros((2, 3))),
        (np.full((2, 2), np.nan), np.zeros((2, 2))),
        (np.full((2, 2), -1.0), np.zeros((2, 2))),
        (np.zeros((0,)), np.zeros((0,))),
    ],
)
def test_depth_stats_bad_input(depth: np.ndarray, ref: np.ndarray) -> None:
    with pytest.raises(InputError):
        metrics.depth_corruption_stats(depth, ref)


def _grid() -> tuple[np.ndarray, np.ndarray]:
    ref = np.zeros((5, 5), bool)
    ref[0, 0] = True  # obstacle in the corner; cells (0,1), (1,0), (1,1) are its tolerance ring
    state = np.zeros((5, 5), np.int8)
    return state, ref


def test_for_fsr_recall_hand_computed() -> None:
    state, ref = _grid()
    # Reference-free cells outside the ring: 25 - 1 - 3 = 21.
    state[4, 4] = 1  # a phantom obstacle
    state[3, 3] = -1  # never seen
    state[1, 1] = 1  # inside the tolerance ring: ignored by FOR/FSR, but counts for recall
    assert metrics.false_obstacle_rate(state, ref) == pytest.approx(1 / 21)
    assert metrics.free_space_recall(state, ref) == pytest.approx(19 / 21)
    assert metrics.obstacle_recall(state, ref) == pytest.approx(1.0)
    state[1, 1] = 0
    assert metrics.obstacle_recall(state, ref) == pytest.approx(0.0)


def test_region_restricts_cells() -> None:
    state, ref = _grid()
    state[4, 4] = 1
    region = np.zeros((5, 5), bool)
    region[4, 3:5] = True
    assert metrics.false_obstacle_rate(state, ref, region) == pytest.approx(0.5)
    assert metrics.free_space_recall(state, ref, region) == pytest.approx(0.5)
    assert np.isnan(metrics.obstacle_recall(state, ref, region))  # no obstacle in the region


@pytest.mark.parametrize(
    "bad",
    [
        {"state": np.zeros((3, 3), np.int8), "reference_occupied": np.zeros((3, 4), bool)},
        {"state": np.full((3, 3), 2, np.int8), "reference_occupied": np.zeros((3, 3), bool)},
        {"state": np.zeros((3, 3), np.int8), "reference_occupied": np.zeros((3, 3), np.uint8)},
        {"state": np.zeros(3, np.int8), "reference_occupied": np.zeros(3, bool)},
    ],
)
def test_costmap_metrics_bad_input(bad: dict[str, np.ndarray]) -> None:
    with pytest.raises(InputError):
        metrics.false_obstacle_rate(**bad)


def test_align_grid_pastes_window() -> None:
    window = np.array([[1, 2], [3, 4]], np.int8)
    out = metrics.align_grid(window, (0.10, 0.05), 0.05, (0.0, 0.0), (3, 4), fill=-1)
    assert out.tolist() == [[-1, -1, -1, -1], [-1, -1, 1, 2], [-1, -1, 3, 4]]
    with pytest.raises(InputError):
        metrics.align_grid(window, (0.12, 0.05), 0.05, (0.0, 0.0), (3, 4))


def test_observed_cells_straight_ahead() -> None:
    k = Intrinsics(width=3, height=3, fx=1.0, fy=1.0, cx=1.0, cy=1.0)
    depth = np.zeros((3, 3), np.float32)
    depth[1, 1] = 1.0  # the centre ray only, 1 m ahead
    t = np.eye(4)
    # Camera optical z along world +x, at (0.025, 0.025, 0.5).
    t[:3, :3] = [[0, 0, 1], [-1, 0, 0], [0, -1, 0]]
    t[:3, 3] = [0.025, 0.025, 0.5]
    obs = metrics.observed_cells(depth, t, k, (0.0, 0.0), (2, 30), 0.05, stride=1)
    assert obs[0, :21].all()  # x from 0.025 to 1.025 m -> columns 0..20
    assert not obs[0, 21:].any() and not obs[1].any()


def test_auprc_hand_computed() -> None:
    scores = np.array([0.9, 0.8, 0.7, 0.6])
    labels = np.array([True, False, True, False])
    # Precision at recall 0.5: 1/1; at recall 1.0: 2/3 -> AP = 0.5 * 1 + 0.5 * 2/3.
    assert metrics.auprc(scores, labels) == pytest.approx(0.5 + 1 / 3)
    assert metrics.auprc(scores, np.zeros(4, bool)) != metrics.auprc(scores, np.zeros(4, bool))  # NaN


def test_auprc_ties_are_one_threshold() -> None:
    assert metrics.auprc(np.array([0.5, 0.5]), np.array([True, False])) == pytest.approx(0.5)


def test_f1_hand_computed() -> None:
    scores = np.array([0.9, 0.8, 0.7, 0.6])
    labels = np.array([True, False, True, False])
    # t = 0.75: predict {0.9, 0.8}: tp 1, fp 1, fn 1 -> 2/4.
    assert metrics.f1_at(scores, labels, 0.75) == pytest.approx(0.5)
    # t = 0.7: tp 2, fp 1 -> 4/5.
    assert metrics.f1_at(scores, labels, 0.7) == pytest.approx(0.8)
    assert metrics.f1_at(scores, labels, 0.95) == 0.0
    f1, thr = metrics.best_f1(scores, labels)
    assert f1 == pytest.approx(0.8)
    assert thr == pytest.approx(0.7)


@given(st.lists(st.tuples(st.floats(0, 1), st.booleans()), min_size=1, max_size=40))
def test_best_f1_dominates_every_threshold(pairs: list[tuple[float, bool]]) -> None:
    s = np.array([p[0] for p in pairs])
    lab = np.array([p[1] for p in pairs])
    best, _ = metrics.best_f1(s, lab)
    for t in np.unique(s):
        assert metrics.f1_at(s, lab, float(t)) <= best + 1e-12
    if lab.any():
        assert 0.0 <= metrics.auprc(s, lab) <= 1.0 + 1e-12


def test_reliability_metrics_bad_input() -> None:
    with pytest.raises(InputError):
        metrics.auprc(np.zeros(3), np.zeros(3, np.uint8))
    with pytest.raises(InputError):
        metrics.f1_at(np.zeros(3), np.zeros(2, bool), 0.5)
    with pytest.raises(InputError):
        metrics.best_f1(np.array([np.nan]), np.array([True]))
