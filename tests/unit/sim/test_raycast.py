import dataclasses

import numpy as np
import pytest

from glareguard.sim import materials as M
from glareguard.sim.raycast import RayHits, cast
from glareguard.sim.scene import Scene
from glareguard.sim.simulator import camera_pose

W, H, F = 41, 31, 20.0
CX, CY = 20.0, 15.0


def _room(glass: bool, cylinder: bool) -> Scene:
    t = 0.2
    boxes = np.array(
        [
            [-t, -t, 0, 4 + t, 0, 3],
            [-t, 4, 0, 4 + t, 4 + t, 3],
            [-t, 0, 0, 0, 4, 3],
            [4, 0, 0, 4 + t, 4, 3],
        ],
        np.float64,
    )
    return Scene(
        category="corridor",
        seed=0,
        bounds_xy_m=(0.0, 0.0, 4.0, 4.0),
        ceiling_z_m=3.0,
        floor_material=M.FLOOR_EPOXY,
        boxes=boxes,
        box_material=np.full(4, M.WALL, np.int32),
        cylinders=np.array([[3.0, 2.0, 0.2, 0.0, 1.0]]) if cylinder else np.zeros((0, 5)),
        cylinder_material=np.array([M.PILLAR], np.int32) if cylinder else np.zeros(0, np.int32),
        glass=np.array([[2.5, 0.0, 0.0, 2.512, 4.0, 3.0]]) if glass else np.zeros((0, 6)),
        lights=np.zeros((0, 3)),
        windows=np.zeros((0, 6)),
        sun_dir=np.array([0.0, 0.0, 1.0]),
    )


def _cast(sc: Scene, pitch_deg: float = 0.0, x_m: float = 1.0) -> RayHits:
    t = camera_pose(x_m, 2.0, 0.0, 0.3, pitch_deg)
    hits = RayHits.empty(H, W)
    room = np.array([0, 0, 0, 4, 4, 3], np.float64)
    cast(
        np.ascontiguousarray(t[:3, 3]),
        np.ascontiguousarray(t[:3, :3]),
        F,
        F,
        CX,
        CY,
        W,
        H,
        sc.boxes,
        sc.box_material,
        sc.cylinders,
        sc.cylinder_material,
        sc.glass,
        sc.glass_cylinders,
        sc.floor_material,
        sc.ceiling_z_m,
        room,
        np.ascontiguousarray(M.MATERIALS[:, M.GLOSSY]),
        20.0,
        hits.depth_gt,
        hits.depth_opaque,
        hits.depth_mirror,
        hits.pane_field,
        hits.material,
        hits.opaque_material,
        hits.point,
        hits.normal,
        hits.glass_normal,
        hits.ray,
        7,
    )
    return hits


def test_wall_and_floor_depth_exact() -> None:
    hits = _cast(_room(False, False))
    # Straight ahead: the wall at x = 4, 3 m away.
    assert hits.depth_gt[15, 20] == pytest.approx(3.0, abs=1e-5)
    assert hits.material[15, 20] == M.WALL
    assert hits.normal[15, 20].tolist() == pytest.approx([-1.0, 0.0, 0.0])
    # A pixel 10 rows below the centre sees the floor at z-depth h * f / (v - cy) = 0.3 * 20 / 10.
    assert hits.depth_gt[25, 20] == pytest.approx(0.6, abs=1e-5)
    assert hits.material[25, 20] == M.FLOOR_EPOXY
    assert hits.point[25, 20, 2] == pytest.approx(0.0, abs=1e-6)
    # The floor is glossy: its mirror image lies beyond the floor point (reflected path to the ceiling).
    assert hits.depth_mirror[25, 20] > hits.depth_gt[25, 20]


def test_glass_cylinder_is_seen_through_with_a_curved_normal() -> None:
    # A bottle of radius 0.1 m centred 1.5 m ahead on the optical axis (camera at x = 1, y = 2).
    sc = dataclasses.replace(_room(False, False), glass_cylinders=np.array([[2.5, 2.0, 0.1, 0.0, 1.0]]))
    hits = _cast(sc)
    assert hits.material[15, 20] == M.GLASS
    assert hits.depth_gt[15, 20] == pytest.approx(1.4, abs=1e-5)  # the near side of the bottle
    assert hits.depth_opaque[15, 20] == pytest.approx(3.0, abs=1e-5)  # the wall, through the bottle
    assert hits.opaque_material[15, 20] == M.WALL
    assert hits.glass_normal[15, 20].tolist() == pytest.approx([-1.0, 0.0, 0.0], abs=1e-6)
    # Off-centre columns see the side: the normal turns towards +-y, as on a real bottle's rim.
    cols = [u for u in range(W) if hits.material[15, u] == M.GLASS]
    assert len(cols) >= 3
    assert hits.glass_normal[15, cols[0], 1] > 0.3 and hits.glass_normal[15, cols[-1], 1] < -0.3
    # A glass cylinder is a solid for the robot and the reference map.
    assert sc.collides(2.5, 2.0, 0.05)
    occ, origin = sc.reference_occupancy(0.05)
    assert occ[int((2.0 - origin[1]) / 0.05), int((2.5 - origin[0]) / 0.05)]


def test_glass_in_front_of_wall() -> None:
    hits = _cast(_room(True, False))
    assert hits.material[15, 20] == M.GLASS
    assert hits.depth_gt[15, 20] == pytest.approx(1.5, abs=1e-5)
    assert hits.depth_opaque[15, 20] == pytest.approx(3.0, abs=1e-5)
    assert hits.opaque_material[15, 20] == M.WALL
    assert abs(hits.glass_normal[15, 20, 0]) == pytest.approx(1.0)
    # Mirror in the pane: 1.5 m to the pane (x = 2.5), then 2.5 m back to the x = 0 wall.
    assert hits.depth_mirror[15, 20] == pytest.approx(4.0, abs=1e-4)


def test_pane_mirrors_the_objects_in_front_of_it() -> None:
    sc = _room(True, False)
    # A carton behind the camera (x 0.3-0.6): the pane's reflected ray meets its face at x = 0.6 before
    # the wall at x = 0, so the mirror image is the carton, 1.5 + 1.9 m down the pixel's ray.
    sc = dataclasses.replace(
        sc,
        boxes=np.vstack([sc.boxes, [[0.3, 1.5, 0.0, 0.6, 2.5, 1.0]]]),
        box_material=np.append(sc.box_material, M.CARTON).astype(np.int32),
    )
    hits = _cast(sc)
    assert hits.depth_mirror[15, 20] == pytest.approx(3.4, abs=1e-4)
    # A ray that reflects up over the carton (it is 1 m high) still meets the wall.
    assert hits.depth_mirror[0, 20] > hits.depth_mirror[15, 20]


def test_pane_field_is_fixed_on_the_pane_not_in_the_image() -> None:
    near, far = _cast(_room(True, False), x_m=1.0), _cast(_room(True, False), x_m=1.5)
    glass = near.material == M.GLASS
    assert glass.any() and np.all(near.pane_field[~glass] == 0.0)
    assert np.all((near.pane_field[glass] >= 0.0) & (near.pane_field[glass] <= 1.0))
    assert np.ptp(near.pane_field[glass]) > 0.05  # a field, not a constant
    # The centre pixel meets the pane at the same world point (2.5, 2.0, 0.3) from both positions.
    assert near.pane_field[15, 20] == pytest.approx(far.pane_field[15, 20], abs=1e-6)
    # Another pixel meets another pane point from the nearer position, and so another value.
    assert near.pane_field[5, 5] != pytest.approx(far.pane_field[5, 5], abs=1e-6)


def test_cylinder_hit() -> None:
    hits = _cast(_room(False, True))
    assert hits.depth_gt[15, 20] == pytest.approx(1.8, abs=1e-5)  # 3.0 - 0.2 - camera at x = 1
    assert hits.opaque_material[15, 20] == M.PILLAR
    assert hits.normal[15, 20].tolist() == pytest.approx([-1.0, 0.0, 0.0], abs=1e-6)


def test_pitch_down_sees_more_floor() -> None:
    flat = _cast(_room(False, False), 0.0)
    down = _cast(_room(False, False), -20.0)
    floor = lambda h: (h.material == M.FLOOR_EPOXY).mean()  # noqa: E731
    assert floor(down) > floor(flat)
