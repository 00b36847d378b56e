from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from glareguard.services.fusion.inflation import Inflater, inflate_numpy, radius_cells
from glareguard.services.fusion.settings import InflationSettings

CFG = InflationSettings()
RES = 0.05


def _nav2(d_m: float) -> int:
    # Nav2 InflationLayer::computeCost, written out by hand.
    if d_m == 0.0:
        return 254
    if d_m <= 0.11:
        return 253
    return int(252 * math.exp(-10.0 * (d_m - 0.11)))


@pytest.mark.parametrize(
    "dr,dc",
    [(0, 0), (0, 1), (0, 2), (1, 1), (0, 3), (2, 2), (0, 5), (3, 4), (0, 10), (0, 11), (0, 12), (8, 8)],
)
def test_costs_at_chosen_distances_follow_nav2(dr: int, dc: int) -> None:
    state = np.zeros((41, 41), np.int8)
    state[20, 20] = 1
    d_cells = math.hypot(dr, dc)
    expected = _nav2(d_cells * RES) if d_cells <= 11 else 0
    for costs in (inflate_numpy(state, RES, CFG), Inflater(RES, CFG).inflate(state)):
        assert costs[20 + dr, 20 + dc] == expected


def test_hand_values() -> None:
    # d = 0.15 m: floor(252 exp(-0.4)) = floor(168.92) = 168; d = 0.55 m: floor(252 exp(-4.4)) = 3.
    state = np.zeros((41, 41), np.int8)
    state[20, 20] = 1
    costs = Inflater(RES, CFG).inflate(state)
    assert costs[20, 23] == 168
    assert costs[20, 31] == 3
    assert costs[20, 32] == 0
    assert radius_cells(0.55, 0.05) == 11


def test_unknown_cells_keep_255_unless_inscribed() -> None:
    state = np.full((21, 21), -1, np.int8)
    state[10, 10] = 1
    for costs in (inflate_numpy(state, RES, CFG), Inflater(RES, CFG).inflate(state)):
        assert costs[10, 10] == 254
        assert costs[10, 12] == 253  # 0.10 m <= inscribed radius wins over unknown
        assert costs[10, 13] == 255  # 168 < 253: stays unknown (inflate_unknown false)
        assert costs[0, 0] == 255
    cfg = InflationSettings(inflate_unknown=True)
    for costs in (inflate_numpy(state, RES, cfg), Inflater(RES, cfg).inflate(state)):
        assert costs[10, 13] == 168
        assert costs[0, 0] == 255


def test_no_obstacle_gives_free_and_unknown() -> None:
    state = np.array([[0, -1], [0, 0]], np.int8)
    assert Inflater(RES, CFG).inflate(state).tolist() == [[0, 255], [0, 0]]


@settings(max_examples=40, deadline=None)
@given(hnp.arrays(np.int8, (18, 23), elements=st.sampled_from([-1, 0, 0, 1])))
def test_numba_stamp_equals_distance_transform(state: np.ndarray) -> None:
    np.testing.assert_array_equal(Inflater(RES, CFG).inflate(state), inflate_numpy(state, RES, CFG))
