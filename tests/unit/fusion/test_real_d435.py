"""Real D435 frames (ClearGrasp real-val, ../shared/data/real/cleargrasp-d435) through every method."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from glareguard.bench.fusion import oracle_reliability
from glareguard.camera import Intrinsics
from glareguard.services.fusion.engine import METHODS, CostmapEngine
from glareguard.services.fusion.settings import FusionSettings

DATA = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "real" / "cleargrasp-d435"
pytestmark = pytest.mark.skipif(not (DATA / "depth").is_dir(), reason="shared real D435 frames not present")

K = Intrinsics(width=1280, height=720, fx=921.0, fy=921.0, cx=642.0, cy=359.0, depth_scale=1000.0)


def _load(name: str) -> tuple[np.ndarray, np.ndarray]:
    raw = np.asarray(Image.open(DATA / "depth" / name), np.float32) / K.depth_scale
    ref = np.asarray(Image.open(DATA / "depth_ref" / name), np.float32) / K.depth_scale
    return raw.astype(np.float32), ref.astype(np.float32)


def _down_looking_pose(height_m: float, pitch_deg: float) -> np.ndarray:
    # Camera looking along +x, tilted down by pitch_deg (tabletop capture; the data set has no poses).
    p = math.radians(pitch_deg)
    t = np.eye(4)
    xc = np.array([0.0, -1.0, 0.0])
    zc = np.array([math.cos(p), 0.0, -math.sin(p)])
    t[:3, 0], t[:3, 2] = xc, zc
    t[:3, 1] = np.cross(zc, xc)
    t[:3, 3] = (0.0, 0.0, height_m)
    return t


@pytest.mark.parametrize("method", METHODS)
def test_real_frames_run_and_holes_are_never_accepted(method: str) -> None:
    cfg = FusionSettings()
    eng = CostmapEngine(cfg, K, method=method)
    pose = _down_looking_pose(1.2, 50.0)
    for name in sorted(p.name for p in (DATA / "depth").glob("*.png")):
        raw, ref = _load(name)
        snap = eng.update(raw, pose, oracle_reliability(raw, ref))
        acc = eng.last_accepted_depth_m
        assert np.all(np.isfinite(snap.occupancy_prob))
        assert np.all((snap.occupancy_prob >= 0) & (snap.occupancy_prob <= 1))
        if method in ("drm_rgf", "validity_gating", "baseline_tsdf"):
            assert np.all(acc[raw == 0.0] == 0.0)  # a hole is never evidence
            assert np.all((acc == 0.0) | (acc == raw))
    assert np.count_nonzero(snap.state >= 0) > 100  # the table top was observed
