"""How ``rules_before.npz`` was made: maps of the code *before* the UpdateRule hook (kept as provenance).

Run against commit 8f452ad4cd97292e5619924f36de82a88d8ce4a3 (where ``VariantEngine`` swapped the
engine's private map), unpacked with ``git archive`` into /tmp/v_base:
``PYTHONPATH=/tmp/v_base .venv/bin/python tests/unit/fusion/data/make_rules_before.py``.
Running it against later code would only copy that code's output; ``test_rules.py`` compares with the file.
"""

import math
import sys
from pathlib import Path

import numpy as np

sys.path.append(str(Path(__file__).resolve().parents[4]))  # tests.unit.fusion.helpers
import glareguard.services.fusion.variants as V
from glareguard.services.fusion.variants import VariantEngine

from glareguard.services.fusion.engine import CostmapEngine
from tests.unit.fusion.helpers import TINY, level_pose, small_settings

assert V.__file__.startswith("/tmp/v_base"), V.__file__


def pitched(x, y, z, yaw, pitch):
    t = level_pose(x, y, z, yaw)
    c, s = math.cos(pitch), math.sin(pitch)
    t[:3, :3] = t[:3, :3] @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]], float)
    return t


rng = np.random.default_rng(20261213)
N = 16
depth = np.zeros((N, *TINY.shape), np.float32)
rel = np.zeros_like(depth)
pose = np.zeros((N, 4, 4))
vv = np.arange(TINY.height, dtype=np.float64)[:, None] * np.ones((1, TINY.width))
for i in range(N):
    cam_x, cam_y, cam_z = 0.05 * i, -0.03 * i, 0.5
    wall = 3.0 - cam_x  # a wall at world x = 3 straight ahead of a level camera
    slope = (vv - TINY.cy) / TINY.fy
    floor = np.where(slope > 0, cam_z / np.maximum(slope, 1e-9), np.inf)
    d = np.minimum(wall, floor) + rng.normal(0.0, 0.01, TINY.shape)
    r = rng.uniform(0.35, 0.75, TINY.shape)
    spikes = rng.random(TINY.shape) < 0.15  # glare: short phantom returns, mostly unreliable
    d[spikes] = rng.uniform(0.5, 2.0, int(spikes.sum()))
    r[spikes] = rng.uniform(0.0, 0.45, int(spikes.sum()))
    d[rng.random(TINY.shape) < 0.1] = 0.0
    r[rng.random(TINY.shape) < 0.08] = 0.3  # exactly at the gate
    r[rng.random(TINY.shape) < 0.04] = 0.0
    depth[i], rel[i] = d.astype(np.float32), r.astype(np.float32)
    pose[i] = pitched(cam_x, cam_y, cam_z, 0.03 * math.sin(i), -0.05 + 0.02 * math.cos(i))
KEEP = (2, 5, 8, 11, 15)
out = {"depth_m": depth, "reliability": rel, "T_world_camera": pose, "keep": np.array(KEEP)}
for tag, ov, make in (
    ("default", (), lambda cfg, b: VariantEngine(cfg, TINY, "rate", backend=b)),
    ("tau0", ("rgf.tau_r=0.0",), lambda cfg, b: VariantEngine(cfg, TINY, "rate", backend=b)),
    ("paper", (), lambda cfg, b: CostmapEngine(cfg, TINY, "drm_rgf", backend=b)),
):
    cfg = small_settings("ranges.mark_range_m=4.0", "ranges.clear_range_m=4.5", *ov)
    res = {}
    for backend in ("numba", "numpy"):
        eng = make(cfg, backend)
        ps, ss, cs, oo = [], [], [], []
        for i in range(N):
            s = eng.update(depth[i], pose[i], rel[i])
            if i in KEEP:
                ps.append(s.occupancy_prob)
                ss.append(s.state)
                cs.append(s.costs)
                oo.append(s.origin_xy_m)
        res[backend] = (np.stack(ps), np.stack(ss), np.stack(cs), np.array(oo))
    for a, b in zip(res["numba"], res["numpy"], strict=True):
        np.testing.assert_array_equal(a, b)
    p, st, c, o = res["numba"]
    print(
        tag,
        "observed",
        int((st[-1] >= 0).sum()),
        "occupied",
        int((st[-1] == 1).sum()),
        "pmax",
        float(p[-1].max()),
    )
    out[f"{tag}_p"], out[f"{tag}_state"], out[f"{tag}_costs"], out[f"{tag}_origin"] = p, st, c, o
np.savez_compressed(Path(__file__).with_name("rules_before.npz"), **out)
