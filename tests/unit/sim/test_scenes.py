import numpy as np
import pytest

from glareguard.errors import InputError
from glareguard.sim import SCENES, make_scene


@pytest.mark.parametrize("category", SCENES)
def test_same_seed_same_scene(category: str) -> None:
    a, b, c = make_scene(category, 5), make_scene(category, 5), make_scene(category, 6)
    assert np.array_equal(a.boxes, b.boxes) and np.array_equal(a.cylinders, b.cylinders)
    assert np.array_equal(a.glass, b.glass)
    assert not (a.boxes.shape == c.boxes.shape and np.array_equal(a.boxes, c.boxes))
    assert not a.collides(*a.start_xy_m, 0.35)
    assert len(a.lights) > 0
    occ, origin = a.reference_occupancy()
    # The outer walls are obstacles on every side.
    assert occ[0].all() and occ[-1].all() and occ[:, 0].all() and occ[:, -1].all()
    assert origin[0] <= -0.2 + 1e-9 and origin[1] <= -0.2 + 1e-9


def test_glass_is_a_real_obstacle() -> None:
    sc = make_scene("glass", 2)
    assert len(sc.glass) >= 3
    occ, origin = sc.reference_occupancy(0.05, (0.1, 2.0))
    for pane in sc.glass:
        cx, cy = 0.5 * (pane[0] + pane[3]), 0.5 * (pane[1] + pane[4])
        col, row = int((cx - origin[0]) / 0.05), int((cy - origin[1]) / 0.05)
        assert occ[row, col], "a 12 mm glass pane must mark its cells"
        assert sc.collides(cx, cy, 0.05)


def test_reference_occupancy_band() -> None:
    sc = make_scene("glass", 2)
    header = sc.boxes[sc.boxes[:, 2] >= 2.0]  # the sliding-door header sits above the band
    assert len(header) >= 1
    occ_low, origin = sc.reference_occupancy(0.05, (0.1, 2.0))
    occ_high, _ = sc.reference_occupancy(0.05, (2.31, 2.9))
    h = header[0]
    col, row = int((0.5 * (h[0] + h[3]) - origin[0]) / 0.05), int((0.5 * (h[1] + h[4]) - origin[1]) / 0.05)
    assert occ_high[row, col]
    # The door gap under the header is free in the band (the robot drives through it).
    assert not occ_low[row, col]


def test_free_space_sampler_is_free() -> None:
    sc = make_scene("window", 1)
    rng = np.random.default_rng(0)
    for _ in range(20):
        x, y = sc.free_space_sampler(rng, 0.3)
        assert not sc.collides(x, y, 0.3)


@pytest.mark.parametrize(("category", "seed"), [("kitchen", 0), ("corridor", -1)])
def test_bad_arguments(category: str, seed: int) -> None:
    with pytest.raises(InputError):
        make_scene(category, seed)


def test_bad_occupancy_arguments() -> None:
    sc = make_scene("corridor", 0)
    with pytest.raises(InputError):
        sc.reference_occupancy(0.0)
    with pytest.raises(InputError):
        sc.reference_occupancy(0.05, (2.0, 0.1))
    with pytest.raises(InputError):
        sc.collides(1.0, 1.0, -0.1)
