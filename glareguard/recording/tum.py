"""TUM RGB-D recordings (docs/design.md section 2): write atomically, read lazily.

Layout::

    rgb/NNNNNN.png       uint8 RGB            rgb.txt          "timestamp rgb/NNNNNN.png"
    depth/NNNNNN.png     uint16, depth_scale  depth.txt        "timestamp depth/NNNNNN.png"
    depth_gt/NNNNNN.png  uint16 (optional; ``depth_ref/`` accepted on read)
    groundtruth.txt      "timestamp tx ty tz qx qy qz qw" (optional), camera pose in the world
    camera.yaml          ROS camera_info keys + depth_scale
    map.yaml + map.pgm   Nav2 reference occupancy (optional)

A recording is written into a hidden sibling folder and renamed into place at the end, so a folder
with the final name is always complete.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import yaml
from PIL import Image

from glareguard.camera import Intrinsics, check_pose
from glareguard.errors import InputError, RecordingError
from glareguard.recording.camera_yaml import read_camera_yaml, write_camera_yaml
from glareguard.recording.nav2_map import ReferenceMap, read_map, write_map

ASSOCIATION_TOL_S = 0.02


@dataclass(frozen=True)
class RecordingFrame:
    """One frame: ``rgb`` uint8 (H, W, 3) or None, ``depth_m`` float32 (H, W) (0 = none),
    ``depth_gt_m`` float32 (H, W) or None, ``T_world_camera`` float64 (4, 4) or None."""

    timestamp: float
    rgb: npt.NDArray[np.uint8] | None
    depth_m: npt.NDArray[np.float32]
    depth_gt_m: npt.NDArray[np.float32] | None = None
    T_world_camera: npt.NDArray[np.float64] | None = None


# ------------------------------------------------------------------------------------------ poses
def matrix_to_tum(t: npt.NDArray[np.float64]) -> tuple[float, ...]:
    """``(tx, ty, tz, qx, qy, qz, qw)`` of a rigid 4x4 (quaternion with qw >= 0)."""
    r = t[:3, :3]
    tr = float(np.trace(r))
    if tr > 0:
        s = np.sqrt(tr + 1.0) * 2
        qw, qx, qy, qz = 0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = np.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2]) * 2
        qw, qx, qy, qz = (r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s
    elif r[1, 1] > r[2, 2]:
        s = np.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2]) * 2
        qw, qx, qy, qz = (r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s
    else:
        s = np.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1]) * 2
        qw, qx, qy, qz = (r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s
    q = np.array([qx, qy, qz, qw])
    q /= np.linalg.norm(q)
    if q[3] < 0:
        q = -q
    return (float(t[0, 3]), float(t[1, 3]), float(t[2, 3]), *(float(v) for v in q))


def tum_to_matrix(
    tx: float, ty: float, tz: float, qx: float, qy: float, qz: float, qw: float
) -> npt.NDArray[np.float64]:
    """The 4x4 pose of a TUM line (the quaternion is normalised)."""
    q = np.array([qx, qy, qz, qw], np.float64)
    n = float(np.linalg.norm(q))
    if not np.isfinite(n) or n < 1e-9:
        raise InputError("quaternion has zero or non-finite norm")
    x, y, z, w = q / n
    t = np.eye(4)
    t[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    t[:3, 3] = (tx, ty, tz)
    return t


# ----------------------------------------------------------------------------------------- writer
def _encode_depth(
    depth: npt.NDArray[np.float32], scale: float, what: str, shape: tuple[int, int]
) -> npt.NDArray[np.uint16]:
    d: npt.NDArray[np.float64] = (
        np.asarray(depth, dtype=np.float64)
        if np.issubdtype(np.asarray(depth).dtype, np.floating)
        else np.asarray(depth)
    )
    if d.shape != shape:
        raise InputError(f"{what} must have shape {shape}, got {d.shape}")
    if not np.issubdtype(d.dtype, np.floating):
        raise InputError(f"{what} must be float metres, got {d.dtype}")
    if not np.all(np.isfinite(d)) or np.any(d < 0):
        raise InputError(f"{what} contains NaN, inf or negative depth")
    scaled = np.rint(d * scale)
    return np.minimum(np.maximum(scaled, 0.0), 65535.0).astype(np.uint16)


def write_recording(
    path: Path | str,
    intrinsics: Intrinsics,
    frames: Iterable[RecordingFrame],
    reference_map: ReferenceMap | None = None,
    overwrite: bool = False,
    info: dict[str, Any] | None = None,
    progress: Callable[[int], None] | None = None,
) -> Path:
    """Write ``frames`` as a TUM RGB-D recording at ``path`` and return it.

    All frames must agree on which optional parts (rgb, depth_gt, pose) they carry. ``info`` goes to
    ``info.yaml`` (e.g. scene, glare level, seed). ``progress(i)`` is called after each frame.
    Raises ``RecordingError`` if ``path`` exists (unless ``overwrite``; a file there is never replaced)
    or cannot be written, and
    ``InputError`` for malformed frames; either way nothing is left under ``path``.
    """
    return write_folder_atomically(
        Path(path),
        overwrite,
        "recording",
        lambda tmp: _write_into(tmp, intrinsics, frames, reference_map, info, progress),
    )


def write_folder_atomically(out: Path, overwrite: bool, what: str, fill: Callable[[Path], None]) -> Path:
    """Run ``fill`` on a hidden sibling folder of ``out`` and rename it into place when it returns.

    ``RecordingError`` if ``out`` is a file (never replaced, even with ``overwrite``), exists and is not
    empty (unless ``overwrite``) or cannot be written; whatever ``fill`` raises propagates. Either way
    nothing is left under ``out`` and the hidden folder is removed.
    """
    if out.exists() and not out.is_dir():  # never replaced, even with overwrite: it is not a recording
        raise RecordingError(f"output folder {out} exists and is not a folder")
    if out.exists() and not overwrite and any(out.iterdir()):
        raise RecordingError(f"output folder {out} already exists and is not empty (use overwrite)")
    parent = out.parent if str(out.parent) else Path(".")
    tmp = parent / f".{out.name}.partial-{os.getpid()}"
    try:
        parent.mkdir(parents=True, exist_ok=True)
        if tmp.exists():
            shutil.rmtree(tmp)
        tmp.mkdir()
    except OSError as exc:
        raise RecordingError(f"cannot write output folder {out}: {exc.strerror or exc}") from exc
    try:
        fill(tmp)
        if out.exists():
            shutil.rmtree(out)
        tmp.rename(out)
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        raise RecordingError(f"cannot write {what} {out}: {exc.strerror or exc}") from exc
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def _write_into(
    folder: Path,
    k: Intrinsics,
    frames: Iterable[RecordingFrame],
    reference_map: ReferenceMap | None,
    info: dict[str, Any] | None,
    progress: Callable[[int], None] | None,
) -> None:
    shape = k.shape
    rgb_lines, depth_lines, gt_lines = (
        ["# timestamp filename"],
        ["# timestamp filename"],
        ["# timestamp tx ty tz qx qy qz qw"],
    )
    layout: tuple[bool, bool, bool] | None = None
    last_ts = -np.inf
    n = 0
    for i, fr in enumerate(frames):
        has = (fr.rgb is not None, fr.depth_gt_m is not None, fr.T_world_camera is not None)
        if layout is None:
            layout = has
            (folder / "depth").mkdir()
            if has[0]:
                (folder / "rgb").mkdir()
            if has[1]:
                (folder / "depth_gt").mkdir()
        elif has != layout:
            raise InputError(f"frame {i} carries rgb/depth_gt/pose {has}, but frame 0 carries {layout}")
        if not np.isfinite(fr.timestamp) or fr.timestamp <= last_ts:
            raise InputError(f"frame {i} timestamp {fr.timestamp} is not finite and increasing")
        last_ts = fr.timestamp
        name = f"{i:06d}.png"
        ts = f"{fr.timestamp:.6f}"
        Image.fromarray(_encode_depth(fr.depth_m, k.depth_scale, f"frame {i} depth_m", shape)).save(
            folder / "depth" / name, compress_level=1
        )
        depth_lines.append(f"{ts} depth/{name}")
        if fr.rgb is not None:
            rgb = np.asarray(fr.rgb)
            if rgb.shape != (*shape, 3) or rgb.dtype != np.uint8:
                raise InputError(f"frame {i} rgb must be uint8 {(*shape, 3)}, got {rgb.dtype} {rgb.shape}")
            Image.fromarray(rgb).save(folder / "rgb" / name, compress_level=1)
            rgb_lines.append(f"{ts} rgb/{name}")
        if fr.depth_gt_m is not None:
            Image.fromarray(_encode_depth(fr.depth_gt_m, k.depth_scale, f"frame {i} depth_gt_m", shape)).save(
                folder / "depth_gt" / name, compress_level=1
            )
        if fr.T_world_camera is not None:
            check_pose(fr.T_world_camera, f"frame {i} T_world_camera")
            gt_lines.append(
                ts
                + " "
                + " ".join(f"{v:.7f}" for v in matrix_to_tum(np.asarray(fr.T_world_camera, np.float64)))
            )
        n += 1
        if progress is not None:
            progress(i)
    if n == 0 or layout is None:
        raise InputError("a recording needs at least one frame")
    (folder / "depth.txt").write_text("\n".join(depth_lines) + "\n", encoding="utf-8")
    if layout[0]:
        (folder / "rgb.txt").write_text("\n".join(rgb_lines) + "\n", encoding="utf-8")
    if layout[2]:
        (folder / "groundtruth.txt").write_text("\n".join(gt_lines) + "\n", encoding="utf-8")
    write_camera_yaml(folder / "camera.yaml", k)
    if reference_map is not None:
        write_map(folder, reference_map)
    if info is not None:
        (folder / "info.yaml").write_text(yaml.safe_dump(info, sort_keys=False), encoding="utf-8")


# ----------------------------------------------------------------------------------------- reader
DEPTH_PNG_MODES = ("I;16", "I;16B", "I;16L", "I")


def check_depth_mode(im: Image.Image, path: Path) -> None:
    """Refuse a depth image that is not 16-bit: an 8-bit PNG holds at most 255 depth units (0.255 m
    at depth_scale 1000), so scoring or fusing it would give plausible-looking nonsense."""
    if im.mode not in DEPTH_PNG_MODES:
        raise RecordingError(f"depth image {path} is {im.mode}, not a 16-bit PNG")


def _read_list(path: Path, fields: int) -> list[list[str]]:
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise RecordingError(f"cannot read {path}: {exc.strerror or exc}") from exc
    rows = []
    for lineno, line in enumerate(text.splitlines(), 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        parts = s.split()
        if len(parts) != fields:
            raise RecordingError(f"{path}:{lineno}: expected {fields} fields, got {len(parts)}: {s!r}")
        try:
            float(parts[0])
        except ValueError as exc:
            raise RecordingError(f"{path}:{lineno}: bad timestamp {parts[0]!r}") from exc
        rows.append(parts)
    return rows


def _associate(ts: npt.NDArray[np.float64], other: npt.NDArray[np.float64]) -> npt.NDArray[np.int64]:
    """For each ``ts``, the index of the nearest ``other`` timestamp, or -1 beyond the tolerance."""
    if len(other) == 0:
        return np.full(len(ts), -1, np.int64)
    order = np.argsort(other)
    srt = other[order]
    pos = np.clip(np.searchsorted(srt, ts), 1, len(srt) - 1) if len(srt) > 1 else np.zeros(len(ts), np.int64)
    left, right = srt[pos - 1] if len(srt) > 1 else srt[pos], srt[pos]
    pick = np.where(np.abs(ts - left) <= np.abs(ts - right), pos - 1, pos) if len(srt) > 1 else pos
    idx = order[pick]
    ok = np.abs(other[idx] - ts) <= ASSOCIATION_TOL_S
    return np.where(ok, idx, -1).astype(np.int64)


class Recording:
    """A recording on disk; frames are decoded on demand by ``frame(i)``."""

    def __init__(self, path: Path) -> None:
        self.path = path
        if not path.is_dir():
            if path.exists():
                raise RecordingError(f"recording {path} is not a folder")
            raise RecordingError(f"recording folder {path} does not exist")
        if (path / "rig.yaml").is_file() and not (path / "camera.yaml").is_file():
            raise RecordingError(
                f"{path} is a rig recording (rig.yaml, one recording per camera): open it with "
                "glareguard.recording.read_rig, or name one camera's folder in it"
            )
        self.intrinsics = read_camera_yaml(path / "camera.yaml")
        depth_txt = path / "depth.txt"
        if not depth_txt.is_file():
            raise RecordingError(f"missing {depth_txt}")
        drows = _read_list(depth_txt, 2)
        if not drows:
            raise RecordingError(f"{depth_txt} lists no frames")
        self.timestamps = np.array([float(r[0]) for r in drows])
        self._depth_files = [path / r[1] for r in drows]
        self._rgb_files: list[Path | None] = [None] * len(drows)
        rgb_txt = path / "rgb.txt"
        if rgb_txt.is_file():
            rrows = _read_list(rgb_txt, 2)
            rts = np.array([float(r[0]) for r in rrows])
            idx = _associate(self.timestamps, rts)
            missing = np.flatnonzero(idx < 0)
            if len(missing):
                raise RecordingError(
                    f"{rgb_txt} does not match {depth_txt}: depth frame at t={self.timestamps[missing[0]]:.6f} "
                    f"has no rgb entry within {ASSOCIATION_TOL_S} s ({len(rrows)} rgb vs {len(drows)} depth entries)"
                )
            self._rgb_files = [path / rrows[j][1] for j in idx]
        self._gt_files: list[Path] | None = None
        for gt_dir in ("depth_gt", "depth_ref"):
            if (path / gt_dir).is_dir():
                self._gt_files = [path / gt_dir / f.name for f in self._depth_files]
                break
        self._poses: list[npt.NDArray[np.float64] | None] = [None] * len(drows)
        gt_txt = path / "groundtruth.txt"
        if gt_txt.is_file():
            grows = _read_list(gt_txt, 8)
            try:
                mats = [tum_to_matrix(*(float(v) for v in r[1:])) for r in grows]
            except (ValueError, InputError) as exc:
                raise RecordingError(f"{gt_txt}: bad pose line: {exc}") from exc
            gidx = _associate(self.timestamps, np.array([float(r[0]) for r in grows]))
            self._poses = [mats[j] if j >= 0 else None for j in gidx]
        for f in [
            *self._depth_files,
            *(f for f in self._rgb_files if f is not None),
            *(self._gt_files or []),
        ]:
            if not f.is_file():
                raise RecordingError(f"recording {path}: listed file {f} is missing")
        self.reference_map: ReferenceMap | None = (
            read_map(path / "map.yaml") if (path / "map.yaml").is_file() else None
        )
        self.info: dict[str, Any] = read_info(path)
        self._read_depth(self._depth_files[0])  # fail early on 8-bit or mis-sized depth

    def __len__(self) -> int:
        return len(self._depth_files)

    def __iter__(self) -> Iterator[RecordingFrame]:
        for i in range(len(self)):
            yield self.frame(i)

    @property
    def has_depth_gt(self) -> bool:
        return self._gt_files is not None

    @property
    def has_poses(self) -> bool:
        return any(p is not None for p in self._poses)

    def _read_depth(self, f: Path) -> npt.NDArray[np.float32]:
        try:
            with Image.open(f) as im:
                check_depth_mode(im, f)
                arr = np.asarray(im)
        except OSError as exc:
            raise RecordingError(f"cannot read depth image {f}: {exc}") from exc
        if arr.shape != self.intrinsics.shape:
            raise RecordingError(f"depth image {f} is {arr.shape}, camera.yaml says {self.intrinsics.shape}")
        return (arr.astype(np.float32) / np.float32(self.intrinsics.depth_scale)).astype(np.float32)

    def frame(self, i: int) -> RecordingFrame:
        """Frame ``i`` (0-based; negative indices count from the end)."""
        n = len(self)
        if not -n <= i < n:
            raise InputError(f"frame index {i} out of range for {n} frames")
        i %= n
        rgb = None
        rf = self._rgb_files[i]
        if rf is not None:
            try:
                with Image.open(rf) as im:
                    rgb = np.asarray(im.convert("RGB"), dtype=np.uint8)
            except OSError as exc:
                raise RecordingError(f"cannot read rgb image {rf}: {exc}") from exc
        gt = self._read_depth(self._gt_files[i]) if self._gt_files is not None else None
        pose = self._poses[i]
        return RecordingFrame(
            timestamp=float(self.timestamps[i]),
            rgb=rgb,
            depth_m=self._read_depth(self._depth_files[i]),
            depth_gt_m=gt,
            T_world_camera=None if pose is None else pose.copy(),
        )


def read_info(path: Path | str) -> dict[str, Any]:
    """A recording's ``info.yaml`` (scene, glare level, seed...) without reading the rest; {} if none."""
    info = Path(path) / "info.yaml"
    if not info.is_file():
        return {}
    try:
        data = yaml.safe_load(info.read_text(encoding="utf-8")) or {}
    except yaml.YAMLError as exc:
        raise RecordingError(f"{info} is not valid YAML: {exc}") from exc
    except OSError as exc:
        raise RecordingError(f"cannot read {info}: {exc.strerror or exc}") from exc
    if not isinstance(data, dict):
        raise RecordingError(f"{info} must hold a mapping, got {type(data).__name__}")
    return data


def read_recording(path: Path | str) -> Recording:
    """Open the TUM RGB-D recording at ``path`` (groundtruth, depth_gt/depth_ref and map optional)."""
    return Recording(Path(path))
