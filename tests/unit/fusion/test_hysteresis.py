from __future__ import annotations

import numpy as np
import pytest

from glareguard.services.fusion.hysteresis import apply_hysteresis, next_state


@pytest.mark.parametrize(
    "p,state,expected",
    [
        (0.575, -1, 0),  # first observation between the thresholds: free
        (0.701, -1, 1),  # p >= T_on: occupied
        (0.69, 0, 0),  # free stays free below T_on
        (0.72, 0, 1),  # free -> occupied at T_on
        (0.60, 1, 1),  # occupied stays while p >= T_off
        (0.50, 1, 1),  # p == T_off is not below it
        (0.49, 1, 0),  # occupied -> free below T_off
        (0.10, -1, 0),
    ],
)
def test_transitions_both_ways(p: float, state: int, expected: int) -> None:
    assert next_state(p, state, 0.7, 0.5) == expected
    s = np.array([[state]], np.int8)
    apply_hysteresis(np.array([[p]], np.float32), s, np.array([[True]]), 0.7, 0.5)
    assert s[0, 0] == expected


def test_unobserved_cells_keep_state() -> None:
    p = np.array([[0.9, 0.1, 0.6]], np.float32)
    s = np.array([[-1, 1, 0]], np.int8)
    apply_hysteresis(p, s, np.array([[False, False, False]]), 0.7, 0.5)
    assert s.tolist() == [[-1, 1, 0]]
