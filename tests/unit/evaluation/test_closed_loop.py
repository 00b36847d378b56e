"""One tiny closed-loop trial per kind of method through the real simulator and engine."""

import math

import pytest

from glareguard.evaluation.jobs import TrialSpec, run_spec


@pytest.mark.parametrize("method", ["baseline_tsdf", "validity_gating"])
def test_tiny_trial_record(method):
    spec = TrialSpec(
        "L0",
        method,
        "window",
        0,
        width=106,
        height=60,
        min_distance_m=2.0,
        max_distance_m=2.5,
        keep_maps=True,
    )
    r = run_spec(spec)
    assert r["key"] == spec.key
    assert r["outcome"] in ("success", "collision", "timeout")
    assert r["frames"] >= 1 and r["distance_m"] >= 0.0
    for k in ("FOR", "FSR"):
        assert 0.0 <= r[k] <= 1.0
    assert r["n_free_cells"] > 0
    assert not math.isnan(r["raw_evidence"]["hole_rate"])
    assert len(r["map_state"]) == len(r["map_reference"])


def test_open_loop_trial_maps_the_ideal_path():
    kw = dict(width=106, height=60, min_distance_m=2.0, max_distance_m=2.5, keep_maps=True)
    closed = run_spec(TrialSpec("L0", "validity_gating", "window", 0, **kw))
    opened = run_spec(TrialSpec("L0", "validity_gating", "window", 0, open_loop=True, **kw))
    assert opened["key"] != closed["key"] and opened["key"].endswith("open-loop")
    assert opened["open_loop"] and not closed["open_loop"]
    # The replay observes exactly the ideal robot's poses: one frame per pose of its trajectory.
    assert opened["trajectory"] == opened["ideal_trajectory"]
    assert opened["frames"] == len(opened["ideal_trajectory"])
    assert opened["outcome"] == "success" and 0.0 <= opened["FOR"] <= 1.0


def _perception(frames_per_step):
    from glareguard.camera import D435_848x480
    from glareguard.evaluation.perception import SimPerception, scene_fusion_settings
    from glareguard.evaluation.scenes import build_scene
    from glareguard.services.fusion.engine import CostmapEngine
    from glareguard.services.fusion.settings import FusionSettings

    scene, profile = build_scene("window", 0, "L0")
    intr = D435_848x480.scaled(106, 60)
    fs, centre = scene_fusion_settings(FusionSettings(), scene)
    engines = [CostmapEngine(fs, intr, "validity_gating") for _ in range(3)]
    return SimPerception(
        scene, "L0", engines[0], engines[1], centre, intr, None, 0, profile=profile,
        map_engine=engines[2], frames_per_step=frames_per_step,
    )  # fmt: skip


def test_each_rendered_frame_is_fused_once_per_camera_frame():
    from glareguard.evaluation.jobs import TrialSpec
    from glareguard.navsim.settings import NavSettings

    assert NavSettings().camera_frames_per_step == 6  # 30 FPS, 0.2 s steps
    assert NavSettings(dt_s=0.01).camera_frames_per_step == 1
    assert "|loop2" in TrialSpec("L0", "validity_gating", "window", 0).key
    one, six = _perception(1), _perception(6)
    from glareguard.evaluation.jobs import make_start_goals  # the start pose of trial 0

    sg = make_start_goals(one.sim.scene, 1, 0, NavSettings(), 2.0, 2.5)[0]
    pose = sg.start
    one.observe(pose)
    six.observe(pose)
    assert (one.engine.frame_index, one.map_engine.frame_index, one.oracle.frame_index) == (1, 1, 1)
    assert (six.engine.frame_index, six.map_engine.frame_index, six.oracle.frame_index) == (6, 6, 1)
    assert len(six.t_fusion_s) == 1
    # A cell hit in every camera frame of the step: Eq. 3 applied six times from the prior 0.5.
    p1, p6 = one.last.occupancy_prob, six.last.occupancy_prob
    hit = p1 > 0.5 + 1e-6
    assert hit.any()
    assert float(p6[hit].max()) == pytest.approx(1.0 - 0.5 * 0.85**6, abs=1e-5)
    assert (six.last.state == 1).sum() > (one.last.state == 1).sum() == 0


def test_frames_per_step_must_be_positive():
    from glareguard.errors import InputError

    with pytest.raises(InputError, match="frames_per_step"):
        _perception(0)
