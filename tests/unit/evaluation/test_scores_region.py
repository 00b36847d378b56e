import numpy as np
import pytest

from glareguard.evaluation.region import align
from glareguard.evaluation.scores import costmap_scores


def test_align_pastes_by_cell_offset():
    # Method window origin (0.1, 0.0) at 0.05 m -> offset 2 columns into a reference grid at (0, 0).
    state = np.array([[1, 0], [0, -1]], np.int8)
    obs = np.array([[1, 0], [0, 0]], np.int8)
    ref = np.zeros((3, 5), bool)
    maps = align(state, (0.1, 0.0), obs, (0.1, 0.0), ref, (0.0, 0.0), 0.05)
    assert maps.state.tolist() == [[-1, -1, 1, 0, -1], [-1, -1, 0, -1, -1], [-1, -1, -1, -1, -1]]
    assert maps.region.sum() == 4 and maps.region[0, 2] and maps.region[1, 3]
    assert maps.surface.tolist()[0] == [False, False, True, False, False]


def test_scores_hand_computed():
    ref = np.zeros((5, 7), bool)
    ref[2, 0] = True  # obstacle in the left column
    region = np.ones((5, 7), bool)
    surface = ref.copy()
    state = np.zeros((5, 7), np.int8)
    state[0, 6] = 1  # one phantom far from the obstacle
    state[4, 5] = -1  # one unknown free cell
    # Reference-free cells outside the 3x3 dilation of (2, 0): 35 - 1 - 5 = 29.
    s = costmap_scores(state, ref, region, surface)
    assert s["n_free_cells"] == 29
    assert s["FOR"] == pytest.approx(1 / 29)
    assert s["FSR"] == pytest.approx(27 / 29)
    assert s["obstacle_recall"] == 0.0  # nothing marked within one cell of (2, 0)
    state[3, 1] = 1  # diagonal neighbour: inside the tolerance, not counted as a false obstacle
    s = costmap_scores(state, ref, region, surface)
    assert s["obstacle_recall"] == 1.0 and s["FOR"] == pytest.approx(1 / 29)
    # An empty surface region gives NaN recall, not a made-up number.
    s = costmap_scores(state, ref, region, np.zeros_like(ref))
    assert np.isnan(s["obstacle_recall"])
