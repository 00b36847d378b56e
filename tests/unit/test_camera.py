import numpy as np
import pytest

from glareguard.camera import D435_848x480, Intrinsics, check_pose
from glareguard.errors import InputError


def test_scaled_keeps_field_of_view() -> None:
    small = D435_848x480.scaled(424, 240)
    assert small.shape == (240, 424)
    assert small.fx == pytest.approx(213.0)
    # The principal point maps through pixel centres: (424 + 0.5) / 2 - 0.5.
    assert small.cx == pytest.approx(211.75)


def test_intrinsics_reject_nonpositive_focal() -> None:
    with pytest.raises(ValueError):
        Intrinsics(width=10, height=10, fx=0.0, fy=1.0, cx=5.0, cy=5.0)


def test_identity_pose_is_rigid() -> None:
    check_pose(np.eye(4))  # rigid: no error
    scaled = np.eye(4)
    scaled[:3, :3] *= 1.01  # the same pose 1 % off orthonormal is refused
    with pytest.raises(InputError):
        check_pose(scaled)


@pytest.mark.parametrize(
    ("pose", "message"),
    [
        (np.eye(3), "shape"),
        (np.full((4, 4), np.nan), "NaN"),
        (np.diag([2.0, 1.0, 1.0, 1.0]), "rigid"),
        (np.diag([-1.0, 1.0, 1.0, 1.0]), "rigid"),
    ],
)
def test_bad_poses(pose: np.ndarray, message: str) -> None:
    with pytest.raises(InputError, match=message):
        check_pose(pose)
