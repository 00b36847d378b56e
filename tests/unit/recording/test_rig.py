"""Rig recordings: rig.yaml plus one TUM recording per camera, read back merged in timestamp order."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from glareguard.camera import Intrinsics
from glareguard.errors import RecordingError
from glareguard.recording import (
    RecordingFrame,
    RigCameraRecording,
    is_rig,
    iter_rig_frames,
    read_recording,
    read_rig,
    write_rig,
)

K_FRONT = Intrinsics(width=8, height=6, fx=5.0, fy=5.0, cx=4.0, cy=3.0, depth_scale=1000.0)
K_LEFT = Intrinsics(width=6, height=4, fx=3.0, fy=3.5, cx=3.0, cy=2.0, depth_scale=5000.0)


def _frames(k: Intrinsics, times: list[float], depth: float, x: float) -> list[RecordingFrame]:
    out = []
    for i, t in enumerate(times):
        pose = np.eye(4)
        pose[0, 3] = x + i
        out.append(
            RecordingFrame(
                timestamp=t,
                rgb=np.full((*k.shape, 3), 10 * i, np.uint8),
                depth_m=np.full(k.shape, depth + 0.1 * i, np.float32),
                T_world_camera=pose,
            )
        )
    return out


def write_two_camera_rig(path: Path) -> Path:
    """front at 0, 1/30, 2/30 s; left at 0.01, 1/30 (a tie with front), 0.09 s: 6 frames."""
    return write_rig(
        path,
        [
            RigCameraRecording("front", K_FRONT, _frames(K_FRONT, [0.0, 1 / 30, 2 / 30], 1.0, 0.0)),
            RigCameraRecording("left", K_LEFT, _frames(K_LEFT, [0.01, 1 / 30, 0.09], 2.0, 10.0)),
        ],
        info={"note": "test"},
    )


def test_rig_round_trip_merges_cameras_in_timestamp_order(tmp_path: Path) -> None:
    path = write_two_camera_rig(tmp_path / "rig")
    assert is_rig(path) and not is_rig(path / "front")
    assert yaml.safe_load((path / "rig.yaml").read_text())["cameras"] == ["front", "left"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rig"]  # no partial folder left
    # each camera folder is an ordinary recording with its own camera model
    assert read_recording(path / "left").intrinsics == K_LEFT
    rig = read_rig(path)
    assert rig.cameras == ["front", "left"] and rig.info == {"note": "test"} and len(rig) == 6
    frames = list(iter_rig_frames(path))
    assert [(f.camera_id, round(f.timestamp, 3)) for f in frames] == [
        ("front", 0.0),
        ("left", 0.01),
        ("front", 0.033),  # a tie goes in rig order
        ("left", 0.033),
        ("front", 0.067),
        ("left", 0.09),
    ]
    for f in frames:
        k = K_FRONT if f.camera_id == "front" else K_LEFT
        assert f.intrinsics == k and f.frame.depth_m.shape == k.shape
        assert f.frame.T_world_camera is not None and f.frame.rgb is not None
    assert np.allclose(frames[1].frame.depth_m, 2.0) and frames[1].frame.T_world_camera[0, 3] == 10.0
    assert (
        np.allclose(frames[5].frame.depth_m, 2.2, atol=1e-3) and frames[5].frame.T_world_camera[0, 3] == 12.0
    )


def test_rig_file_naming_a_missing_camera_folder_is_refused(tmp_path: Path) -> None:
    path = write_two_camera_rig(tmp_path / "rig")
    (path / "rig.yaml").write_text(yaml.safe_dump({"cameras": ["front", "left", "rear"]}))
    with pytest.raises(RecordingError, match=r"names camera 'rear', but the rig has no folder .*rear"):
        read_rig(path)


def test_rig_file_with_a_camera_twice_is_refused(tmp_path: Path) -> None:
    path = write_two_camera_rig(tmp_path / "rig")
    (path / "rig.yaml").write_text(yaml.safe_dump({"cameras": ["front", "left", "front"]}))
    with pytest.raises(RecordingError, match="camera id 'front' appears twice"):
        read_rig(path)


@pytest.mark.parametrize(
    ("doc", "needle"),
    [
        ("cameras: []\n", "at least one camera"),
        ("cameras: [Front]\n", "camera id 'Front' is not valid"),
        ("cameras: front\n", r"must hold 'cameras: \[id, ...\]'"),
        ("cameras: [front\n", "not valid YAML"),
    ],
)
def test_bad_rig_files_are_refused(tmp_path: Path, doc: str, needle: str) -> None:
    path = write_two_camera_rig(tmp_path / "rig")
    (path / "rig.yaml").write_text(doc)
    with pytest.raises(RecordingError, match=needle):
        read_rig(path)


def test_a_broken_camera_recording_names_the_camera(tmp_path: Path) -> None:
    path = write_two_camera_rig(tmp_path / "rig")
    (path / "left" / "camera.yaml").unlink()
    with pytest.raises(RecordingError, match="camera 'left': missing camera file"):
        read_rig(path)


def test_writing_two_cameras_with_one_id_is_refused_and_leaves_nothing(tmp_path: Path) -> None:
    cams = [
        RigCameraRecording("front", K_FRONT, _frames(K_FRONT, [0.0], 1.0, 0.0)),
        RigCameraRecording("front", K_LEFT, _frames(K_LEFT, [0.0], 1.0, 0.0)),
    ]
    with pytest.raises(RecordingError, match="camera id 'front' appears twice"):
        write_rig(tmp_path / "rig", cams)
    assert list(tmp_path.iterdir()) == []


def test_a_failing_camera_leaves_no_rig_and_an_existing_rig_needs_overwrite(tmp_path: Path) -> None:
    bad = [
        RigCameraRecording("front", K_FRONT, _frames(K_FRONT, [0.0], 1.0, 0.0)),
        RigCameraRecording("left", K_LEFT, _frames(K_FRONT, [0.0], 1.0, 0.0)),  # wrong frame size
    ]
    with pytest.raises(Exception, match="shape"):
        write_rig(tmp_path / "rig", bad)
    assert list(tmp_path.iterdir()) == []
    path = write_two_camera_rig(tmp_path / "rig")
    with pytest.raises(RecordingError, match="already exists"):
        write_two_camera_rig(path)
    write_rig(path, [RigCameraRecording("rear", K_FRONT, _frames(K_FRONT, [0.5], 1.0, 0.0))], overwrite=True)
    assert read_rig(path).cameras == ["rear"] and not (path / "front").exists()


def test_simulated_rig_recording_has_each_camera_at_its_mount(tmp_path: Path) -> None:
    from glareguard.services.source.settings import STANDARD_RIG
    from glareguard.sim.sequence import record_rig_sequence

    k = Intrinsics(width=16, height=12, fx=9.0, fy=9.0, cx=8.0, cy=6.0, depth_scale=1000.0)
    done: list[int] = []
    path = record_rig_sequence(
        tmp_path / "sim", "corridor", "L1", 2, STANDARD_RIG[:2], intrinsics=k, progress=done.append
    )
    assert done == [0, 1, 2, 3]
    rig = read_rig(path)
    assert rig.cameras == ["front", "left"] and rig.info["mounts"]["left"]["yaw_deg"] == 90.0
    frames = list(rig)
    assert [f.camera_id for f in frames] == ["front", "left", "front", "left"]
    front, left = frames[0].frame.T_world_camera, frames[1].frame.T_world_camera
    assert front is not None and left is not None
    # the left camera looks 90 degrees to the left of the front one (optical axis = third column,
    # both pitched down alike) and sits 0.15 m to the left of it
    fz, lz = front[:2, 2], left[:2, 2]
    assert float(fz[0] * lz[1] - fz[1] * lz[0]) == pytest.approx(float(np.hypot(*fz)) ** 2, abs=1e-6)
    assert float(np.dot(fz, lz)) == pytest.approx(0.0, abs=1e-6)
    assert float(np.hypot(*(left[:2, 3] - front[:2, 3]))) == pytest.approx(0.15, abs=1e-6)
    assert rig.recordings["left"].has_depth_gt and rig.recordings["left"].reference_map is not None


def test_opening_a_rig_as_one_recording_says_it_is_a_rig(tmp_path: Path) -> None:
    path = write_two_camera_rig(tmp_path / "rig")
    with pytest.raises(RecordingError, match="is a rig recording"):
        read_recording(path)
