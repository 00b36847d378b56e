import math

import numpy as np
import pytest

from glareguard.errors import InputError
from glareguard.navsim.planner import path_blocked, path_length_m, plan_path
from glareguard.navsim.settings import PlannerSettings

CFG = PlannerSettings(cost_weight=3.0, unknown_cost=40.0)


def test_straight_path_on_free_grid_is_the_row():
    costs = np.zeros((5, 9), np.uint8)
    path = plan_path(costs, (2, 0), (2, 8), CFG)
    assert path is not None
    assert path.tolist() == [[2, c] for c in range(9)]


def test_wall_forces_detour_through_the_gap():
    costs = np.zeros((7, 7), np.uint8)
    costs[:, 3] = 254
    costs[6, 3] = 0  # the only gap, bottom row
    path = plan_path(costs, (0, 0), (0, 6), CFG)
    assert path is not None
    assert [6, 3] in path.tolist()
    assert all(costs[r, c] < 253 for r, c in path)


def test_no_path_returns_none():
    costs = np.zeros((5, 5), np.uint8)
    costs[:, 2] = 253
    assert plan_path(costs, (0, 0), (0, 4), CFG) is None


def test_inflated_cells_are_avoided_when_a_cheap_way_exists():
    costs = np.zeros((3, 5), np.uint8)
    costs[1, 1:4] = 200  # middle row expensive
    path = plan_path(costs, (1, 0), (1, 4), CFG)
    assert path is not None
    # Going around (rows 0 or 2) costs ~ 2 sqrt2 + 2 = 4.83 < straight 1 + 3 * (1 + 3 * 200/252) = 11.1
    assert all(r != 1 for r, _ in path[1:-1])


def test_unknown_is_traversable_at_its_cost():
    costs = np.full((3, 3), 255, np.uint8)
    path = plan_path(costs, (0, 0), (2, 2), CFG)
    assert path is not None and path.tolist() == [[0, 0], [1, 1], [2, 2]]


def test_escape_radius_lets_the_robot_leave_a_blocked_start():
    costs = np.zeros((5, 5), np.uint8)
    costs[1:4, 1:4] = 253
    assert plan_path(costs, (2, 2), (0, 4), CFG) is None
    assert plan_path(costs, (2, 2), (0, 4), CFG, escape_radius_cells=2) is not None


def test_goal_radius_stops_at_the_edge_of_a_blocked_goal():
    costs = np.zeros((5, 9), np.uint8)
    costs[2, 8] = 254
    path = plan_path(costs, (2, 0), (2, 8), CFG, goal_radius_cells=1)
    assert path is not None
    r, c = path[-1]
    assert costs[r, c] < 253 and max(abs(r - 2), abs(c - 8)) <= 1


@pytest.mark.parametrize(
    ("costs", "start", "goal"),
    [
        (np.zeros((3, 3), np.float32), (0, 0), (1, 1)),
        (np.zeros((3,), np.uint8), (0, 0), (1, 1)),
        (np.zeros((3, 3), np.uint8), (5, 0), (1, 1)),
        (np.zeros((3, 3), np.uint8), (0, 0), (1, -1)),
    ],
)
def test_bad_inputs_raise(costs, start, goal):
    with pytest.raises(InputError):
        plan_path(costs, start, goal, CFG)


def test_path_length_and_blocked():
    pts = np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 5.0]])
    assert path_length_m(pts) == pytest.approx(6.0)
    assert path_length_m(pts[:1]) == 0.0
    costs = np.zeros((3, 3), np.uint8)
    cells = np.array([[0, 0], [1, 1], [2, 2]])
    assert not path_blocked(costs, cells)
    costs[2, 2] = 254
    assert path_blocked(costs, cells)
    assert path_blocked(costs, cells, from_index=2)
    costs[2, 2] = 255  # unknown does not block
    assert not path_blocked(costs, cells)


def test_diagonal_cost_is_sqrt2_per_step():
    costs = np.zeros((4, 4), np.uint8)
    path = plan_path(costs, (0, 0), (3, 3), CFG)
    assert path is not None and len(path) == 4
    assert path_length_m(path.astype(float)) == pytest.approx(3 * math.sqrt(2))
