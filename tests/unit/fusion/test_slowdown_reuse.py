"""The slow-down policy (causes in order, the ungated-share window) and the map-reuse bounds."""

from __future__ import annotations

import numpy as np
import pytest

from glareguard.services.fusion.reuse import MapReuse, pose_change
from glareguard.services.fusion.slowdown import SlowdownPolicy


def test_causes_in_order_of_severity() -> None:
    p = SlowdownPolicy(window_s=1.0, max_ungated_share=0.02)
    assert p.decide(0.0, fallback=False, degraded=False).reason == "clear"
    assert p.decide(0.0, fallback=False, degraded=True).reason == "low_reliability"
    p.record(0.0, gated=False)
    d = p.decide(0.0, fallback=False, degraded=True)
    assert (d.active, d.reason, d.ungated_share) == (True, "ungated_frames", 1.0)
    assert p.decide(0.0, fallback=True, degraded=True).reason == "reliability_stale"


def test_the_share_is_over_the_window_and_ages_out() -> None:
    p = SlowdownPolicy(window_s=1.0, max_ungated_share=0.02)
    for k in range(98):
        p.record(k * 0.01, gated=True)
    p.record(0.98, gated=False)
    p.record(0.99, gated=False)
    assert p.ungated_share(0.99) == pytest.approx(0.02)
    assert not p.decide(0.99, False, False).active  # at the limit, not over it
    p.record(0.995, gated=False)
    assert p.decide(0.995, False, False).reason == "ungated_frames"
    assert p.decide(2.1, False, False).reason == "clear"  # everything aged out
    assert p.ungated_share(2.1) == 0.0


@pytest.mark.parametrize(("window_s", "share"), [(0.0, 0.1), (-1.0, 0.1), (1.0, 1.0), (1.0, -0.1)])
def test_bad_policy_settings(window_s: float, share: float) -> None:
    with pytest.raises(ValueError):
        SlowdownPolicy(window_s, share)


def _pose(x: float, yaw_deg: float) -> np.ndarray:
    c, s = np.cos(np.radians(yaw_deg)), np.sin(np.radians(yaw_deg))
    t = np.eye(4)
    t[:2, :2] = [[c, -s], [s, c]]
    t[0, 3] = x
    return t


def test_pose_change() -> None:
    dt, dr = pose_change(_pose(0.0, 0.0), _pose(0.03, 2.0))
    assert dt == pytest.approx(0.03) and dr == pytest.approx(2.0)


def test_reuse_within_age_translation_and_rotation_only() -> None:
    r: MapReuse[str] = MapReuse(max_age_s=0.1, max_translation_m=0.05, max_rotation_deg=3.0)
    assert r.find(_pose(0, 0), 0) is None  # nothing kept yet
    r.keep("map", _pose(0.0, 0.0), 1_000_000_000)
    assert r.find(_pose(0.02, 1.0), 1_050_000_000) == "map"
    assert r.find(_pose(0.02, 1.0), 900_000_000) == "map"  # either side in time
    assert r.find(_pose(0.02, 1.0), 1_200_000_000) is None  # too old
    assert r.find(_pose(0.08, 0.0), 1_050_000_000) is None  # moved too far
    assert r.find(_pose(0.0, 5.0), 1_050_000_000) is None  # turned too much
    r.reset()
    assert r.find(_pose(0.0, 0.0), 1_000_000_000) is None
