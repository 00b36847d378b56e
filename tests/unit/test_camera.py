import numpy as np
import pytest

from glareguard.camera import D435_848x480, Intrinsics, backproject, camera_to_world, check_pose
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


# Back-projection: a 3 x 2 camera whose numbers make every coordinate exact in binary.
TINY = Intrinsics(width=3, height=2, fx=2.0, fy=4.0, cx=1.0, cy=0.5)
TINY_DEPTH = np.array([[2.0, 0.0, 4.0], [0.0, 1.0, 0.0]], np.float32)


def test_backproject_hand_values() -> None:
    # (u, v, d) = (0, 0, 2): x = (0 - 1) / 2 * 2 = -1, y = (0 - 0.5) / 4 * 2 = -0.25; (2, 0, 4): x = 2,
    # y = -0.5; (1, 1, 1): x = 0, y = 0.125. Holes (d = 0) give no point; row-major order.
    pts = backproject(TINY_DEPTH, TINY)
    assert pts.dtype == np.float64 and pts.shape == (3, 3)
    assert np.array_equal(pts, [[-1.0, 2.0, 0.0], [-0.25, -0.5, 0.125], [2.0, 4.0, 1.0]])
    assert np.array_equal(backproject(TINY_DEPTH.astype(np.float64), TINY), pts)


def test_backproject_stride_and_mask() -> None:
    # stride 2 keeps the lattice pixels (0, 0) and (2, 0) at their full-image coordinates
    assert np.array_equal(backproject(TINY_DEPTH, TINY, stride=2), [[-1.0, 2.0], [-0.25, -0.5], [2.0, 4.0]])
    valid = np.ones(TINY.shape, bool)
    valid[0, 0] = False
    assert np.array_equal(backproject(TINY_DEPTH, TINY, valid), [[2.0, 0.0], [-0.5, 0.125], [4.0, 1.0]])
    # a mask never turns a hole into a point
    assert backproject(np.zeros(TINY.shape, np.float32), TINY, np.ones(TINY.shape, bool)).shape == (3, 0)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize(("stride", "n"), [(1, 35), (2, 12), (3, 6), (7, 1), (9, 1)])
def test_backproject_good_shapes(dtype: type, stride: int, n: int) -> None:
    k = Intrinsics(width=7, height=5, fx=3.0, fy=3.0, cx=3.0, cy=2.0)
    pts = backproject(np.ones(k.shape, dtype), k, stride=stride)
    assert pts.shape == (3, n) and pts.dtype == np.float64 and pts.flags.c_contiguous


@pytest.mark.parametrize(
    ("depth", "kwargs", "message"),
    [
        (np.ones((2, 3, 1), np.float32), {}, "shape"),
        (np.ones(3, np.float32), {}, "shape"),
        (np.ones((3, 2), np.float32), {}, "shape"),
        (np.ones((2, 3), np.uint16), {}, "float32 or float64"),
        (np.ones((2, 3), np.float16), {}, "float32 or float64"),
        ([[1.0, 1.0, 1.0], [1.0, 1.0, 1.0]], {}, "float32 or float64"),
        (TINY_DEPTH, {"valid": np.ones(TINY.shape, np.uint8)}, "valid"),
        (TINY_DEPTH, {"valid": np.ones((3, 2), bool)}, "valid"),
        (TINY_DEPTH, {"stride": 0}, "stride"),
        (TINY_DEPTH, {"stride": 1.5}, "stride"),
        (TINY_DEPTH, {"stride": True}, "stride"),
    ],
)
def test_backproject_bad_inputs(depth: object, kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(InputError, match=message):
        backproject(depth, TINY, **kwargs)  # type: ignore[arg-type]


def test_camera_to_world_hand_values() -> None:
    # a quarter turn about z (x -> y) and a shift (1, 2, 3): (1, 0, 0) -> (1, 3, 3), (0, 2, -1) -> (-1, 2, 2)
    pose = np.array([[0.0, -1.0, 0.0, 1.0], [1.0, 0.0, 0.0, 2.0], [0.0, 0.0, 1.0, 3.0], [0.0, 0.0, 0.0, 1.0]])
    pts = camera_to_world(np.array([[1.0, 0.0], [0.0, 2.0], [0.0, -1.0]]), pose)
    assert pts.dtype == np.float64 and np.array_equal(pts, [[1.0, -1.0], [3.0, 2.0], [3.0, 2.0]])
    assert camera_to_world(np.zeros((3, 0)), pose).shape == (3, 0)


@pytest.mark.parametrize(
    ("points", "pose", "message"),
    [
        (np.zeros((4, 3)), np.eye(4), r"\(3, N\)"),
        (np.zeros(3), np.eye(4), r"\(3, N\)"),
        (np.zeros((3, 4), np.float32), np.eye(4), "float64"),
        (np.zeros((3, 4)), np.eye(4)[:3], r"\(4, 4\)"),
    ],
)
def test_camera_to_world_bad_inputs(points: np.ndarray, pose: np.ndarray, message: str) -> None:
    with pytest.raises(InputError, match=message):
        camera_to_world(points, pose)
