import numpy as np
import pytest

from glareguard.errors import InputError
from glareguard.sim import SCENES, make_scene
from glareguard.sim.trajectory import make_trajectory


@pytest.mark.parametrize("category", SCENES)
def test_collision_free_and_smooth(category: str) -> None:
    sc = make_scene(category, 4)
    tr = make_trajectory(sc, 240, seed=1, fps=30.0, speed_m_s=0.5)
    assert len(tr) == 240 and tr.timestamps_s[1] == pytest.approx(1 / 30)
    for x, y, _ in tr.poses:
        assert not sc.collides(float(x), float(y), 0.3)
    step = np.hypot(np.diff(tr.poses[:, 0]), np.diff(tr.poses[:, 1]))
    assert step.max() <= 0.5 / 30 + 1e-9
    assert step.sum() > 1.0  # it actually drives
    dyaw = np.abs((np.diff(tr.poses[:, 2]) + np.pi) % (2 * np.pi) - np.pi)
    assert dyaw.max() <= 0.8 / 30 + 1e-9
    again = make_trajectory(sc, 240, seed=1)
    assert np.array_equal(tr.poses, again.poses)


def test_bad_arguments() -> None:
    sc = make_scene("corridor", 0)
    with pytest.raises(InputError):
        make_trajectory(sc, 0)
    with pytest.raises(InputError):
        make_trajectory(sc, 10, fps=0.0)
