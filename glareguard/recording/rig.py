"""Rig recordings: one TUM-layout recording per camera of a multi-camera rig, in one folder.

Layout::

    rig.yaml             "cameras: [front, left, ...]" (the rig's camera ids, in rig order), optional "info"
    front/               a complete TUM-layout recording of camera "front" (glareguard.recording.tum):
                         rgb/, depth/, rgb.txt, depth.txt, camera.yaml (this camera's model),
                         groundtruth.txt (this camera's pose in the world), depth_gt/, map.* optional
    left/                the same for camera "left"
    ...

Every camera folder is an ordinary recording that every single-camera tool reads as it is; ``rig.yaml``
is what makes the folder a rig. Camera ids follow the wire's pattern (``RgbdFrame.camera_id``: lower
case letter, then letters, digits, ``_`` or ``-``, at most 32) and are unique. All cameras share one
clock: ``read_rig(path)`` merges the cameras' frames in timestamp order (equal timestamps in rig order).

A rig is written into a hidden sibling folder and renamed into place at the end, like a recording.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import yaml

from glareguard.camera import CAMERA_ID_PATTERN, Intrinsics
from glareguard.errors import InputError, RecordingError
from glareguard.recording.nav2_map import ReferenceMap
from glareguard.recording.tum import Recording, RecordingFrame, write_folder_atomically, write_recording

RIG_FILE = "rig.yaml"
CAMERA_ID_RE = re.compile(CAMERA_ID_PATTERN)


@dataclass(frozen=True)
class RigCameraRecording:
    """What ``write_rig`` writes for one camera: its id, its camera model and its frames."""

    camera_id: str
    intrinsics: Intrinsics
    frames: Iterable[RecordingFrame]
    reference_map: ReferenceMap | None = None
    info: dict[str, Any] | None = None


@dataclass(frozen=True)
class RigFrame:
    """One frame of a rig recording: the camera that took it, that camera's model, the frame."""

    camera_id: str
    intrinsics: Intrinsics
    frame: RecordingFrame

    @property
    def timestamp(self) -> float:
        return self.frame.timestamp


def check_camera_ids(ids: Sequence[str], where: str) -> None:
    """``RecordingError`` unless ``ids`` is a non-empty list of unique, well-formed camera ids."""
    if not ids:
        raise RecordingError(f"{where}: a rig needs at least one camera")
    seen: set[str] = set()
    for cid in ids:
        if not isinstance(cid, str) or not CAMERA_ID_RE.match(cid):
            raise RecordingError(
                f"{where}: camera id {cid!r} is not valid (a lower-case letter, then letters, digits, "
                "'_' or '-', at most 32)"
            )
        if cid in seen:
            raise RecordingError(f"{where}: camera id {cid!r} appears twice (each camera needs its own id)")
        seen.add(cid)


def is_rig(path: Path | str) -> bool:
    """Whether ``path`` is a rig recording folder (it holds ``rig.yaml``)."""
    return (Path(path) / RIG_FILE).is_file()


# ----------------------------------------------------------------------------------------- writer
def write_rig(
    path: Path | str,
    cameras: Sequence[RigCameraRecording],
    overwrite: bool = False,
    info: dict[str, Any] | None = None,
) -> Path:
    """Write a rig recording at ``path`` (one TUM recording per camera, then ``rig.yaml``); return it.

    The cameras are written one after another (each camera's frames are consumed in turn). Raises
    ``RecordingError`` for bad or repeated camera ids, an existing ``path`` (unless ``overwrite``; a
    file there is never replaced) or a write failure, and ``InputError`` for malformed frames; either
    way nothing is left under ``path``.
    """
    out = Path(path)
    ids = [c.camera_id for c in cameras]
    check_camera_ids(ids, f"rig {out}")

    def fill(tmp: Path) -> None:
        for cam in cameras:
            write_recording(tmp / cam.camera_id, cam.intrinsics, cam.frames, cam.reference_map, info=cam.info)
        doc: dict[str, Any] = {"cameras": ids}
        if info is not None:
            doc["info"] = info
        (tmp / RIG_FILE).write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")

    return write_folder_atomically(out, overwrite, "rig recording", fill)


# ----------------------------------------------------------------------------------------- reader
def read_rig_file(path: Path) -> tuple[list[str], dict[str, Any]]:
    """The camera ids and the info of a rig's ``rig.yaml`` (``path`` is the rig folder)."""
    f = path / RIG_FILE
    try:
        doc = yaml.safe_load(f.read_text(encoding="utf-8"))
    except OSError as exc:
        raise RecordingError(f"cannot read {f}: {exc.strerror or exc}") from exc
    except yaml.YAMLError as exc:
        raise RecordingError(f"{f} is not valid YAML: {exc}") from exc
    if not isinstance(doc, dict) or not isinstance(doc.get("cameras"), list):
        raise RecordingError(f"{f} must hold 'cameras: [id, ...]', the rig's camera ids in order")
    ids: list[str] = doc["cameras"]
    check_camera_ids(ids, str(f))
    info = doc.get("info") or {}
    if not isinstance(info, dict):
        raise RecordingError(f"{f}: 'info' must be a mapping")
    return ids, info


class RigRecording:
    """A rig recording on disk: ``cameras`` (ids in rig order), ``recordings[id]``, merged frames.

    ``order`` lists every frame as ``(camera index, frame index)`` in timestamp order (ties in rig
    order); ``frame(j)`` decodes the ``j``-th of them.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        if not path.is_dir():
            if path.exists():
                raise RecordingError(f"rig recording {path} is not a folder")
            raise RecordingError(f"rig recording folder {path} does not exist")
        if not (path / RIG_FILE).is_file():
            raise RecordingError(f"{path} has no {RIG_FILE}, so it is not a rig recording")
        self.cameras, self.info = read_rig_file(path)
        self.recordings: dict[str, Recording] = {}
        for cid in self.cameras:
            sub = path / cid
            if not sub.is_dir():
                raise RecordingError(
                    f"{path / RIG_FILE} names camera {cid!r}, but the rig has no folder {sub} "
                    f"(folders there: {sorted(p.name for p in path.iterdir() if p.is_dir()) or 'none'})"
                )
            try:
                self.recordings[cid] = Recording(sub)
            except RecordingError as exc:
                raise RecordingError(f"rig {path}, camera {cid!r}: {exc}") from exc
        cam_idx = np.concatenate(
            [np.full(len(self.recordings[c]), i, np.int64) for i, c in enumerate(self.cameras)]
        )
        frame_idx = np.concatenate([np.arange(len(self.recordings[c]), dtype=np.int64) for c in self.cameras])
        ts = np.concatenate([self.recordings[c].timestamps for c in self.cameras])
        perm = np.lexsort((cam_idx, ts))  # by timestamp, then rig order
        self.timestamps: npt.NDArray[np.float64] = ts[perm].astype(np.float64)
        self.order: list[tuple[int, int]] = [(int(cam_idx[j]), int(frame_idx[j])) for j in perm]

    def __len__(self) -> int:
        return len(self.order)

    def intrinsics(self, camera_id: str) -> Intrinsics:
        return self.recordings[camera_id].intrinsics

    def frame(self, j: int) -> RigFrame:
        """The ``j``-th frame of the rig in timestamp order."""
        n = len(self)
        if not -n <= j < n:
            raise InputError(f"frame index {j} out of range for {n} frames")
        ci, fi = self.order[j % n]
        cid = self.cameras[ci]
        rec = self.recordings[cid]
        return RigFrame(cid, rec.intrinsics, rec.frame(fi))

    def __iter__(self) -> Iterator[RigFrame]:
        for j in range(len(self)):
            yield self.frame(j)


def read_rig(path: Path | str) -> RigRecording:
    """Open the rig recording at ``path`` (``rig.yaml`` plus one TUM recording per camera)."""
    return RigRecording(Path(path))


def iter_rig_frames(path: Path | str) -> Iterator[RigFrame]:
    """Every frame of the rig at ``path``, all cameras merged in timestamp order (ties in rig order)."""
    yield from read_rig(path)
