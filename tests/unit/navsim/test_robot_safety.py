import math

import numpy as np
import pytest

from glareguard.errors import InputError
from glareguard.navsim.grid import GridFrame
from glareguard.navsim.robot import Pose2D, integrate, limit_command, wrap_angle
from glareguard.navsim.safety import lethal_ahead
from glareguard.navsim.settings import NavSettings, RobotSettings


def test_straight_motion():
    p = integrate(Pose2D(1.0, 2.0, math.pi / 2), 0.5, 0.0, 2.0)
    assert (p.x_m, p.y_m) == pytest.approx((1.0, 3.0))


def test_quarter_circle():
    # v = 0.5, w = 0.5 -> radius 1; a quarter turn from (0,0) heading +x ends at (1, 1) heading +y.
    p = integrate(Pose2D(0.0, 0.0, 0.0), 0.5, 0.5, math.pi)
    assert (p.x_m, p.y_m, p.yaw_rad) == pytest.approx((1.0, 1.0, math.pi / 2))


def test_limits():
    cfg = RobotSettings(max_speed_mps=0.5, max_yaw_rate_rps=1.0, max_accel_mps2=1.0)
    assert limit_command(2.0, 5.0, 0.0, 0.2, cfg) == pytest.approx((0.2, 1.0))  # accel-limited
    assert limit_command(2.0, -5.0, 0.45, 0.2, cfg) == pytest.approx((0.5, -1.0))
    assert limit_command(-1.0, 0.0, 0.5, 0.2, cfg) == (0.0, 0.0)  # forward only, braking immediate


def test_wrap_angle():
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(-3 * math.pi / 2) == pytest.approx(math.pi / 2)


FRAME = GridFrame((0.0, 0.0), 0.1, (20, 20))


def _costs_with(row: int, col: int) -> np.ndarray:
    c = np.zeros((20, 20), np.uint8)
    c[row, col] = 254
    return c


def test_lethal_ahead_box():
    pose = Pose2D(1.0, 1.0, 0.0)  # cell (10, 10), facing +x
    # Centre of cell (10, 14) is at x = 1.45: 0.45 m ahead, inside r + stop = 0.2 + 0.3.
    assert lethal_ahead(_costs_with(10, 14), FRAME, pose, 0.2, 0.3)
    # Cell (10, 16): 0.65 m ahead, outside.
    assert not lethal_ahead(_costs_with(10, 16), FRAME, pose, 0.2, 0.3)
    # Behind the robot.
    assert not lethal_ahead(_costs_with(10, 7), FRAME, pose, 0.2, 0.3)
    # Beside: lateral 0.35 m > radius.
    assert not lethal_ahead(_costs_with(13, 12), FRAME, pose, 0.2, 0.3)
    # Inflated (253) cells do not stop the robot.
    c = _costs_with(10, 14)
    c[10, 14] = 253
    assert not lethal_ahead(c, FRAME, pose, 0.2, 0.3)
    # Facing +y, the same cell is beside.
    assert not lethal_ahead(_costs_with(10, 14), FRAME, Pose2D(1.0, 1.0, math.pi / 2), 0.2, 0.3)


def test_grid_frame():
    f = GridFrame((-1.0, 2.0), 0.5, (4, 6))
    assert f.cell_of(-0.9, 2.1) == (0, 0)
    assert f.cell_of(0.26, 3.9) == (3, 2)
    assert f.centre_of(3, 2) == pytest.approx((0.25, 3.75))
    assert f.inside(3, 5) and not f.inside(4, 0) and not f.inside(0, -1)
    assert f.centres_of(np.array([[3, 2]])).tolist() == [[0.25, 3.75]]
    with pytest.raises(InputError):
        GridFrame((0.0, 0.0), 0.0, (2, 2))
    with pytest.raises(InputError):
        GridFrame((0.0, 0.0), 0.1, (0, 2))


def test_settings_time_limit_and_validation():
    s = NavSettings()
    assert s.time_limit_s(5.0) == pytest.approx(2.5 * 5.0 / 0.5 + 15.0)
    with pytest.raises(ValueError):
        NavSettings.model_validate({"slowdown": {"slow_speed_mps": 0.9}})
