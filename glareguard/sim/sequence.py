"""Sequences: a scene, a trajectory and a simulator together; written as TUM RGB-D recordings, or as a
rig recording (one TUM recording per camera of a rig, ``glareguard.recording.rig``)."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any, Protocol

from glareguard.camera import D435_848x480, Intrinsics
from glareguard.errors import InputError
from glareguard.recording import (
    RecordingFrame,
    ReferenceMap,
    RigCameraRecording,
    write_recording,
    write_rig,
)
from glareguard.sim.corruption.profile import GLARE_LEVELS
from glareguard.sim.rig import mount_base_pose, rig_simulators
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
    info = _sim_info(scene, glare, seed, n_frames, camera_height_m, camera_pitch_deg)
    return write_recording(
        out, intrinsics, frames, reference_map=ref, overwrite=overwrite, info=info, progress=progress
    )


def _sim_info(
    scene: str, glare: str, seed: int, n_frames: int, camera_height_m: float, camera_pitch_deg: float
) -> dict[str, Any]:
    """``info.yaml`` of a simulated recording: how to make it again."""
    return {
        "source": "glareguard.sim",
        "scene": scene,
        "glare": glare,
        "seed": seed,
        "frames": n_frames,
        "camera_height_m": camera_height_m,
        "camera_pitch_deg": camera_pitch_deg,
    }


class RigMount(Protocol):
    """A rig camera: its id and where it sits on the base (``services.source.settings.RigCamera``)."""

    id: str
    x_m: float
    y_m: float
    yaw_deg: float


def record_rig_sequence(
    out: Path,
    scene: str,
    glare: str,
    n_frames: int,
    cameras: Sequence[RigMount],
    seed: int = 0,
    intrinsics: Intrinsics = D435_848x480,
    overwrite: bool = False,
    progress: Callable[[int], None] | None = None,
    camera_height_m: float = 0.3,
    camera_pitch_deg: float = -10.0,
) -> Path:
    """Simulate a sequence seen by a rig of ``cameras`` and write it as a rig recording to ``out``.

    The base follows one trajectory; camera ``i`` renders from its mount at every pose with its own
    simulator (``glareguard.sim.rig.rig_simulators``: seed ``seed + i``, so the first camera's frames
    are the single camera's), and all cameras share the trajectory's timestamps. Each camera folder
    gets depth_gt, its groundtruth poses and the Nav2 reference map. ``progress(i)`` counts frames of
    all cameras together (``n_frames * len(cameras)``).
    """
    check_choice(scene, glare)
    if n_frames < 1:
        raise InputError(f"frames must be >= 1, got {n_frames}")
    if not cameras:
        raise InputError("a rig needs at least one camera")
    sc = make_scene(scene, seed)
    occ, origin = sc.reference_occupancy(MAP_RESOLUTION_M, MAP_BAND_M)
    ref = ReferenceMap(occupied=occ, origin_xy_m=origin, resolution_m=MAP_RESOLUTION_M)
    traj = make_trajectory(sc, n_frames, seed=seed, fps=30.0)
    sims = rig_simulators(
        sc,
        glare,
        len(cameras),
        intrinsics,
        seed=seed,
        camera_height_m=camera_height_m,
        camera_pitch_deg=camera_pitch_deg,
    )

    def frames(ci: int) -> Iterator[RecordingFrame]:
        sim, cam = sims[ci], cameras[ci]
        for i, (ts, (x, y, yaw)) in enumerate(zip(traj.timestamps_s, traj.poses, strict=True)):
            f = sim.render(sim.camera_pose(*mount_base_pose(cam, float(x), float(y), float(yaw))))
            yield RecordingFrame(
                timestamp=float(ts),
                rgb=f.rgb,
                depth_m=f.depth_m,
                depth_gt_m=f.depth_gt_m,
                T_world_camera=f.T_world_camera,
            )
            if progress is not None:
                progress(ci * n_frames + i)

    info = _sim_info(scene, glare, seed, n_frames, camera_height_m, camera_pitch_deg)
    recs = [
        RigCameraRecording(
            camera_id=cam.id,
            intrinsics=intrinsics,
            frames=frames(ci),
            reference_map=ref,
            info={
                **info,
                "camera_id": cam.id,
                "seed": seed + ci,
                "mount": {"x_m": cam.x_m, "y_m": cam.y_m, "yaw_deg": cam.yaw_deg},
            },
        )
        for ci, cam in enumerate(cameras)
    ]
    rig_info = {
        **info,
        "mounts": {cam.id: {"x_m": cam.x_m, "y_m": cam.y_m, "yaw_deg": cam.yaw_deg} for cam in cameras},
    }
    return write_rig(out, recs, overwrite=overwrite, info=rig_info)
