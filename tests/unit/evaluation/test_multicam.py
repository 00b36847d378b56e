"""Closed loop with a camera rig: every rig camera fused into the one costmap the planner sees."""

from __future__ import annotations

import math

import numpy as np
import pytest

from glareguard.camera import D435_848x480
from glareguard.errors import ConfigError, InputError
from glareguard.evaluation.jobs import TrialSpec, fusion_settings_for, make_engine, run_spec, trial_rig
from glareguard.evaluation.perception import SimPerception, scene_fusion_settings
from glareguard.evaluation.scenes import build_scene
from glareguard.navsim.goals import make_start_goals
from glareguard.navsim.robot import Pose2D
from glareguard.navsim.settings import NavSettings
from glareguard.services.fusion.engine import CostmapEngine
from glareguard.services.source.settings import STANDARD_RIG
from glareguard.sim.rig import mount_base_pose

TINY = dict(width=106, height=60, min_distance_m=2.0, max_distance_m=2.5)


def _perception(cameras: int, spec: TrialSpec) -> tuple[SimPerception, Pose2D]:
    nav = NavSettings()
    scene, profile = build_scene(spec.scene, spec.scene_seed, spec.glare)
    intr = D435_848x480.scaled(spec.width, spec.height)
    fs, centre = scene_fusion_settings(fusion_settings_for(spec, nav), scene)
    start = make_start_goals(scene, 1, spec.scene_seed, nav, 2.0, 2.5)[0].start
    p = SimPerception(
        scene,
        spec.glare,
        make_engine(spec, fs, intr),
        CostmapEngine(fs, intr, "validity_gating"),
        centre,
        intr,
        None,
        seed=7,
        profile=profile,
        frames_per_step=6,
        rig=trial_rig(cameras),
    )
    return p, start


def _beside(p: SimPerception, pose: Pose2D) -> np.ndarray:
    """Cells 0.4-1.2 m to the left and right of the robot, no further than 0.3 m ahead or behind."""
    snap = p.last_map
    assert snap is not None
    rows, cols = np.indices(snap.state.shape)
    x = snap.origin_xy_m[0] + (cols + 0.5) * snap.resolution_m - pose.x_m
    y = snap.origin_xy_m[1] + (rows + 0.5) * snap.resolution_m - pose.y_m
    c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
    fwd, left = c * x + s * y, -s * x + c * y
    mask = (np.abs(fwd) <= 0.3) & (np.abs(left) >= 0.4) & (np.abs(left) <= 1.2)
    return snap.state[mask]


def test_side_cameras_map_cells_beside_the_robot() -> None:
    spec = TrialSpec("L0", "validity_gating", "corridor", 0, cameras=3, **TINY)
    front, pose = _perception(1, spec)
    rig, _ = _perception(3, spec)
    for _ in range(3):  # 0.6 s standing still: enough evidence for the hysteresis to mark walls
        front.observe(pose)
        view = rig.observe(pose)
    assert [c.id for c in rig.rig] == ["front", "left", "right"]
    assert rig.engine.cameras == ("front", "left", "right") and front.engine.cameras == ("front",)
    alone, both = _beside(front, pose), _beside(rig, pose)
    assert (alone != -1).sum() == 0  # the front camera cannot see beside the robot
    assert (both != -1).sum() > 20 and (both == 1).sum() > 0  # the side cameras map the corridor walls
    # the planner's costmap is the rig's: more lethal (254) and fewer unknown (255) cells than the front's
    assert front.last is not None
    assert (view.costs == 254).sum() > (front.last.costs == 254).sum()
    assert (view.costs == 255).sum() < (front.last.costs == 255).sum()
    # the region engine fused the clean depth of every camera too
    assert rig.oracle.cameras == ("front", "left", "right")


def test_rig_mounts_face_their_side() -> None:
    left, right = STANDARD_RIG[1], STANDARD_RIG[2]
    x, y, yaw = mount_base_pose(left, 1.0, 2.0, 0.0)
    assert (x, y) == pytest.approx((1.0, 2.15)) and yaw == pytest.approx(math.pi / 2)
    x, y, yaw = mount_base_pose(right, 1.0, 2.0, math.pi / 2)  # robot facing +y: right is +x
    assert (x, y) == pytest.approx((1.15, 2.0)) and yaw == pytest.approx(0.0)
    assert mount_base_pose(STANDARD_RIG[0], 1.0, 2.0, 0.3) == (1.0, 2.0, 0.3)  # front: the pose itself


def test_three_camera_trial_runs_and_records_the_rig() -> None:
    one = TrialSpec("L2", "spatial_median", "corridor", 0, **TINY)
    three = TrialSpec("L2", "spatial_median", "corridor", 0, cameras=3, **TINY)
    assert one.key == TrialSpec("L2", "spatial_median", "corridor", 0, cameras=1, **TINY).key
    assert "cams" not in one.key and three.key == one.key + "|cams3"
    r = run_spec(three)
    assert r["outcome"] in ("success", "collision", "timeout")
    assert r["cameras"] == ["front", "left", "right"] and r["frames"] >= 1
    assert 0.0 <= r["FOR"] <= 1.0 and 0.0 <= r["obstacle_recall"] <= 1.0


def test_rig_sizes_outside_the_standard_rig_and_tsdf_rigs_are_refused() -> None:
    with pytest.raises(ConfigError, match="front, left, right, rear"):
        trial_rig(5)
    with pytest.raises(InputError, match="fuses one camera only"):
        run_spec(TrialSpec("L0", "baseline_tsdf", "window", 0, cameras=3, **TINY))


def test_study_pairs_the_same_tasks_across_rigs_and_checks_its_methods() -> None:
    from glareguard.evaluation.multicam import parse_camera_counts, study_specs
    from glareguard.evaluation.profiles import get_profile

    prof = get_profile("quick")
    groups = study_specs(prof, "m.onnx", ("drm_rgf:rate", "spatial_median"), (1, 3), 4)
    assert set(groups) == {(m, n) for m in ("drm_rgf:rate", "spatial_median") for n in (1, 3)}
    for m in ("drm_rgf:rate", "spatial_median"):
        one, three = groups[(m, 1)], groups[(m, 3)]
        assert [s.key + "|cams3" for s in one] == [s.key for s in three]
        assert [s.scene for s in one] == ["corridor", "glass", "window", "corridor"]
        assert all(s.glare == "L2" and s.width == prof.width for s in one + three)
    assert parse_camera_counts("1,3") == (1, 3)
    with pytest.raises(ConfigError, match="unknown method"):
        study_specs(prof, None, ("drm_rgf:nope",), (1, 3), 1)
    with pytest.raises(ConfigError, match="one camera only"):
        study_specs(prof, None, ("baseline_tsdf",), (1, 3), 1)
    with pytest.raises(ConfigError, match="distinct"):
        parse_camera_counts("3,3")


def test_profile_cameras_reach_every_planned_trial() -> None:
    from glareguard.evaluation.plan import build_plan
    from glareguard.evaluation.profiles import get_profile

    specs = build_plan(get_profile("tiny", cameras=3), None).all_specs()
    assert specs and all(s.cameras == 3 and s.key.endswith("|cams3") for s in specs)
    assert all(s.cameras == 1 for s in build_plan(get_profile("tiny"), None).all_specs())
