"""TUM RGB-D recordings with camera.yaml, optional reference depth and a Nav2 reference map."""

from glareguard.recording.nav2_map import ReferenceMap, read_map, write_map
from glareguard.recording.tum import Recording, RecordingFrame, read_recording, write_recording

__all__ = [
    "Recording",
    "RecordingFrame",
    "ReferenceMap",
    "read_map",
    "read_recording",
    "write_map",
    "write_recording",
]
