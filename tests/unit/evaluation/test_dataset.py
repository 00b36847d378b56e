"""``glareguard eval --dataset`` on a tiny TUM recording written from the simulator."""

import json

import numpy as np
import pytest

from glareguard.camera import D435_848x480
from glareguard.errors import RecordingError
from glareguard.evaluation.dataset import evaluate_recording, run_dataset_evaluation
from glareguard.recording import RecordingFrame, ReferenceMap, write_recording
from glareguard.sim import Simulator, make_scene


class ConstReliability:
    def predict(self, rgb, depth_m, prev_depth_m=None):
        return np.ones(depth_m.shape, np.float32)


def _recording(tmp_path, with_map=True):
    k = D435_848x480.scaled(106, 60)
    scene = make_scene("window", 0)
    sim = Simulator(scene, "L0", intrinsics=k)
    x, y = scene.start_xy_m
    frames = []
    for i in range(3):
        T = sim.camera_pose(x, y + 0.05 * i, np.pi / 2)
        f = sim.render(T)
        frames.append(RecordingFrame(float(i) / 30, f.rgb, f.depth_m, f.depth_gt_m, f.T_world_camera))
    occ, origin = scene.reference_occupancy()
    ref = ReferenceMap(occ, origin, 0.05) if with_map else None
    return write_recording(tmp_path / "rec", k, frames, ref)


def test_recording_rows(tmp_path):
    rows = evaluate_recording(_recording(tmp_path), ConstReliability())
    assert [r["method"] for r in rows] == [
        "baseline_tsdf",
        "validity_gating",
        "spatial_median",
        "temporal_rejection",
        "drm_rgf",
    ]
    for r in rows:
        assert r["frames"] == 3
        assert 0.0 <= r["FOR"] <= 1.0 and 0.0 <= r["FSR"] <= 1.0
        assert r["hole_rate"] is not None
    # R = 1 everywhere: DRM+RGF accepts exactly the valid pixels, as validity gating does.
    by = {r["method"]: r for r in rows}
    assert by["drm_rgf"]["hole_rate"] == pytest.approx(by["validity_gating"]["hole_rate"])


def test_recording_without_map_is_refused(tmp_path):
    with pytest.raises(RecordingError, match="map.yaml"):
        evaluate_recording(_recording(tmp_path, with_map=False), ConstReliability())


def test_run_writes_report(tmp_path, monkeypatch):
    import glareguard.evaluation.dataset as ds

    class Est(ConstReliability):
        model_id, tau_r = "const", 0.3

        def __init__(self, *a, **k):
            pass

        def setup(self):
            pass

    monkeypatch.setattr("glareguard.services.reliability.estimator.ReliabilityEstimator", Est)
    monkeypatch.setattr(ds, "resolve_model", lambda m: m)
    rec = _recording(tmp_path)
    res = run_dataset_evaluation([rec], tmp_path / "out", None, "glareguard eval --dataset rec")
    assert len(res["rows"]) == 5
    assert json.loads((tmp_path / "out" / "results.json").read_text())["mode"] == "dataset"
    md = (tmp_path / "out" / "report.md").read_text()
    assert "Spatial median" in md and "false_obstacle_rate" in md
