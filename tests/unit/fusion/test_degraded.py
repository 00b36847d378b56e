from __future__ import annotations

import numpy as np
import pytest

from glareguard.services.fusion.degraded import DegradedMonitor
from glareguard.services.fusion.engine import CostmapEngine
from glareguard.services.fusion.settings import DegradedSettings

from .helpers import TINY, level_pose, small_settings


def test_ratio_denominators() -> None:
    m = DegradedMonitor(DegradedSettings())
    assert m.ratio(n_low_valid=30, n_valid=100, n_low_all=80, n_pixels=200) == 0.3
    assert m.ratio(0, 0, 0, 200) == 1.0  # no valid pixel: nothing trustworthy
    a = DegradedMonitor(DegradedSettings(denominator="all"))
    assert a.ratio(30, 100, 80, 200) == 0.4


def test_smoothing_with_on_off_hysteresis() -> None:
    m = DegradedMonitor(DegradedSettings(alpha=0.5, on_ratio=0.5, off_ratio=0.35))
    seq = [0.2, 1.0, 0.8, 0.3, 0.3, 0.3]
    # s: 0.2, 0.6 (on), 0.7, 0.5, 0.4 (still on: >= 0.35), 0.35 (still on), then 0.0 -> 0.175 off
    expected = [(0.2, False), (0.6, True), (0.7, True), (0.5, True), (0.4, True), (0.35, True)]
    for r, (s, on) in zip(seq, expected, strict=True):
        st = m.update(r)
        assert st.smoothed == pytest.approx(s)
        assert st.degraded is on
    st = m.update(0.0)
    assert st.smoothed == pytest.approx(0.175) and st.degraded is False
    m.reset()
    assert m.smoothed is None and not m.degraded


def test_engine_reports_ratio_of_valid_pixels() -> None:
    eng = CostmapEngine(small_settings("degraded.alpha=1.0"), TINY)
    depth = np.zeros(TINY.shape, np.float32)
    depth[:, :8] = 2.0  # 96 valid pixels
    rel = np.ones(TINY.shape, np.float32)
    rel[:6, :8] = 0.1  # 48 of them unreliable; holes' reliability does not count
    rel[:, 8:] = 0.0
    snap = eng.update(depth, level_pose(0.05, 0.05, 1.0), rel)
    assert snap.low_reliability_ratio == 0.5
    assert snap.degraded is True
    rel[:6, :8] = 1.0
    snap = eng.update(depth, level_pose(0.05, 0.05, 1.0), rel)
    assert snap.low_reliability_ratio == 0.0
    assert snap.degraded is False
