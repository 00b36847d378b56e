"""Sequences: a scene, a trajectory and a simulator together; written as TUM RGB-D recordings."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

from glareguard.camera import D435_848x480, Intrinsics
from glareguard.errors import InputError
from glareguard.recording import RecordingFrame, ReferenceMap, write_recording
from glareguard.sim.corruption.profile import GLARE_LEVELS
from glareguard.sim.scenes import SCENES, make_scene
from glareguard.sim.simulator import SimFrame, Simulator
from glareguard.sim.trajectory import make_trajectory

MAP_RESOLUTION_M = 0.05
MAP_BAND_M = (0.1, 2.0)


def check_choice(scene: str, glare: str) -> None:
    if scene not in SCENES:
        raise InputError(f"unknown scene {scene!r}; choose one of {', '.join(SCENES)}")
    if glare not in GLARE_LEVELS:
        raise InputError(f"unknown glare level {glare!r}; choose one of {', '.join(GLARE_LEVELS)}")


def simulate_sequence(
    scene: str,
    glare: str,
    n_frames: int,
    seed: int = 0,
    intrinsics: Intrinsics = D435_848x480,
    fps: float = 30.0,
    camera_height_m: float = 0.3,
    camera_pitch_deg: float = -10.0,
) -> Iterator[tuple[float, SimFrame]]:
    """Yield ``(timestamp_s, frame)`` along a collision-free trajectory; the seed fixes scene, path, glare."""
    check_choice(scene, glare)
    if n_frames < 1:
        raise InputError(f"frames must be >= 1, got {n_frames}")
    sc = make_scene(scene, seed)
    traj = make_trajectory(sc, n_frames, seed=seed, fps=fps)
    sim = Simulator(
        sc,
        glare,
        intrinsics=intrinsics,
        seed=seed,
        camera_height_m=camera_height_m,
        camera_pitch_deg=camera_pitch_deg,
    )
    for ts, (x, y, yaw) in zip(traj.timestamps_s, traj.poses, strict=True):
        yield float(ts), sim.render(sim.camera_pose(float(x), float(y), float(yaw)))


def record_sequence(
    out: Path,
    scene: str,
    glare: str,
    n_frames: int,
    seed: int = 0,
    intrinsics: Intrinsics = D435_848x480,
    overwrite: bool = False,
    progress: Callable[[int], None] | None = None,
    camera_height_m: float = 0.3,
    camera_pitch_deg: float = -10.0,
) -> Path:
    """Simulate a sequence and write it (with depth_gt, groundtruth and the Nav2 reference map) to ``out``."""
    check_choice(scene, glare)
    if n_frames < 1:
        raise InputError(f"frames must be >= 1, got {n_frames}")
    sc = make_scene(scene, seed)
    occ, origin = sc.reference_occupancy(MAP_RESOLUTION_M, MAP_BAND_M)
    ref = ReferenceMap(occupied=occ, origin_xy_m=origin, resolution_m=MAP_RESOLUTION_M)
    frames = (
        RecordingFrame(
            timestamp=ts,
            rgb=f.rgb,
            depth_m=f.depth_m,
            depth_gt_m=f.depth_gt_m,
            T_world_camera=f.T_world_camera,
        )
        for ts, f in simulate_sequence(
            scene,
            glare,
            n_frames,
            seed,
            intrinsics,
            camera_height_m=camera_height_m,
            camera_pitch_deg=camera_pitch_deg,
        )
    )
    info = {
        "source": "glareguard.sim",
        "scene": scene,
        "glare": glare,
        "seed": seed,
        "frames": n_frames,
        "camera_height_m": camera_height_m,
        "camera_pitch_deg": camera_pitch_deg,
    }
    return write_recording(
        out, intrinsics, frames, reference_map=ref, overwrite=overwrite, info=info, progress=progress
    )
