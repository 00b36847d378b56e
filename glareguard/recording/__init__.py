"""TUM RGB-D recordings with camera.yaml, optional reference depth and a Nav2 reference map; rig
recordings (one TUM recording per camera, ``rig.yaml``: glareguard.recording.rig)."""

from glareguard.recording.nav2_map import ReferenceMap, read_map, write_map
from glareguard.recording.rig import (
    RigCameraRecording,
    RigFrame,
    RigRecording,
    is_rig,
    iter_rig_frames,
    read_rig,
    write_rig,
)
from glareguard.recording.tum import Recording, RecordingFrame, read_info, read_recording, write_recording

__all__ = [
    "Recording",
    "RecordingFrame",
    "ReferenceMap",
    "RigCameraRecording",
    "RigFrame",
    "RigRecording",
    "is_rig",
    "iter_rig_frames",
    "read_info",
    "read_map",
    "read_recording",
    "read_rig",
    "write_map",
    "write_recording",
    "write_rig",
]
