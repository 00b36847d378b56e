"""The exact simulated corpus the shipped DRM-Net was trained on (made before ``glareguard sim corpus``).

``python -m glareguard.training.sim_corpus OUT_DIR [FRAMES=40] [SEEDS=4] [TABLETOP=0]`` writes one TUM
recording per (seed, scene, glare level) with the simulator of ``glareguard.sim`` (scene seed 100 + s,
simulator seed 1000 + s, trajectory seed s, 30 FPS, 0.5 m/s), then TABLETOP table-top recordings per
seed (``glareguard.sim.tabletop``: levels L0 / L1 in turn, scene and path seed 500 + TABLETOP s + k, the
RGB-aligned intrinsics; the shipped model's corpus has 4 per seed, its navigation-only predecessor none) and
``splits.json``: seeds 0-1 train, 2 val, 3 test, so every split holds every scene and glare level and
no trajectory is in two splits. For new corpora use ``glareguard sim corpus``; this module only pins
how the shipped model's data was made.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt

from glareguard.recording import write_recording
from glareguard.recording.tum import RecordingFrame
from glareguard.sim import GLARE_LEVELS, SCENES, Simulator, make_scene
from glareguard.sim.tabletop import TABLETOP, TABLETOP_INTRINSICS, make_tabletop_scene, tabletop_poses
from glareguard.sim.trajectory import make_trajectory

ROLES = ("train", "train", "val", "test")


def record(
    path: Path,
    sim: Simulator,
    poses: Sequence[npt.NDArray[np.float64]],
    timestamps_s: Sequence[float],
    info: dict[str, object],
) -> None:
    """Render ``sim`` at each ``T_world_camera`` of ``poses`` and write the frames as a recording."""
    recorded = []
    for t, pose in zip(timestamps_s, poses, strict=True):
        f = sim.render(pose)
        recorded.append(RecordingFrame(float(t), f.rgb, f.depth_m, f.depth_gt_m, f.T_world_camera))
    write_recording(path, sim.intrinsics, recorded, overwrite=True, info=info)


def make_corpus(out: Path, frames: int = 40, seeds: int = 4, tabletop: int = 0) -> dict[str, list[str]]:
    """Write the corpus and return its splits."""
    out.mkdir(parents=True, exist_ok=True)
    splits: dict[str, list[str]] = {"train": [], "val": [], "test": []}
    for seed in range(seeds):
        role = ROLES[seed % len(ROLES)]
        for scene_name in SCENES:
            for glare in GLARE_LEVELS:
                name = f"{scene_name}_{glare}_s{seed}"
                scene = make_scene(scene_name, 100 + seed)
                sim = Simulator(scene, glare, seed=1000 + seed)
                traj = make_trajectory(scene, frames, seed=seed)
                poses = [sim.camera_pose(x, y, yaw) for x, y, yaw in traj.poses[:frames]]
                info = {"scene": scene_name, "glare": glare, "seed": seed}
                record(out / name, sim, poses, list(traj.timestamps_s[:frames]), info)
                splits[role].append(name)
                print(name, flush=True)
        for k in range(tabletop):
            glare = ("L0", "L1")[k % 2]
            name = f"tabletop_{glare}_s{seed}_{k}"
            scene = make_tabletop_scene(500 + tabletop * seed + k)
            sim = Simulator(scene, glare, intrinsics=TABLETOP_INTRINSICS, seed=1000 + seed)
            poses = list(tabletop_poses(scene, frames, seed=500 + tabletop * seed + k))
            info = {"scene": TABLETOP, "glare": glare, "seed": seed}
            record(out / name, sim, poses, [i / 30.0 for i in range(frames)], info)
            splits[role].append(name)
            print(name, flush=True)
    (out / "splits.json").write_text(json.dumps(splits, indent=2) + "\n", encoding="utf-8")
    return splits


if __name__ == "__main__":
    make_corpus(Path(sys.argv[1]), *(int(a) for a in sys.argv[2:5]))
