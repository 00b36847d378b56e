import numpy as np
import pytest

from glareguard.camera import check_pose
from glareguard.errors import InputError
from glareguard.sim import Simulator, make_scene
from glareguard.sim.corruption import ARTIFACT_NAMES
from glareguard.sim.tabletop import (
    TABLE_TOP_Z_M,
    TABLETOP_INTRINSICS,
    make_tabletop_scene,
    tabletop_poses,
)

SEE = ARTIFACT_NAMES.index("glass_see_through")


def test_same_seed_same_scene_and_bottles_stand_on_the_table() -> None:
    a, b = make_tabletop_scene(3), make_tabletop_scene(3)
    assert np.array_equal(a.glass_cylinders, b.glass_cylinders) and np.array_equal(a.boxes, b.boxes)
    assert not np.array_equal(a.glass_cylinders, make_tabletop_scene(4).glass_cylinders)
    for seed in range(6):
        g = make_tabletop_scene(seed).glass_cylinders
        assert g.shape[1] == 5 and len(g) >= 1
        assert np.all(g[:, 3] == TABLE_TOP_Z_M) and np.all(g[:, 4] > g[:, 3])
        assert np.all((g[:, 2] > 0.02) & (g[:, 2] < 0.05))


def test_poses_are_rigid_and_look_down_at_the_table() -> None:
    sc = make_tabletop_scene(1)
    poses = tabletop_poses(sc, 20, 1)
    assert poses.shape == (20, 4, 4)
    xmin, ymin, xmax, ymax = sc.bounds_xy_m
    centre = np.array([(xmin + xmax) / 2, (ymin + ymax) / 2, TABLE_TOP_Z_M])
    for t in poses:
        check_pose(t)
        eye, z = t[:3, 3], t[:3, 2]
        assert 0.3 < eye[2] - TABLE_TOP_Z_M < 0.6
        assert z[2] < -0.4  # looking down
        to_centre = (centre - eye) / np.linalg.norm(centre - eye)
        assert float(z @ to_centre) > 0.98
    step = np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1)
    assert np.all(step < 0.01)  # ~0.1 m/s at 30 FPS


def test_bottles_show_see_through_depth_too_far() -> None:
    sc = make_tabletop_scene(2)
    sim = Simulator(sc, "L0", intrinsics=TABLETOP_INTRINSICS, seed=2)
    f = sim.render(tabletop_poses(sc, 1, 2)[0])
    see = f.artifact_code == SEE
    assert see.sum() > 500
    # Through a hollow bottle the pattern lands on the cloth behind it: deeper than the glass.
    assert np.median(f.depth_m[see] - f.depth_gt_m[see]) > 0.02
    # Most of the image is the table at close range.
    assert 0.3 < float(np.median(f.depth_gt_m[f.depth_gt_m > 0])) < 1.2


def test_bad_inputs_are_refused() -> None:
    with pytest.raises(InputError):
        make_tabletop_scene(-1)
    with pytest.raises(InputError):
        tabletop_poses(make_tabletop_scene(0), 0, 0)
    with pytest.raises(InputError):
        tabletop_poses(make_scene("corridor", 0), 5, 0)
