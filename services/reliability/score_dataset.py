"""Score a TUM-layout recording with DRM-Net: one 16-bit reliability PNG per depth frame.

Reads ``depth.txt`` (and ``rgb.txt`` when present) itself, so it works on any TUM-style folder:
depth images may be uint16 PNG (divided by ``depth_scale`` from ``camera.yaml``, default 1000 when the
file gives none), float32 TIFF or ``.npy`` in metres; an 8-bit depth PNG is refused, as by the
recording reader (``glareguard.recording.tum.check_depth_mode``). Each colour frame is matched to the depth frame
with the nearest timestamp within ``max_dt_s`` (TUM's associate.py default, 0.02 s). Everything that
deviates from the happy path is counted and reported, never silently fixed: depth frames without a
colour frame (scored with zero RGB channels), NaN/inf/negative depth (treated as holes), and colour
frames whose resolution differs from depth (resized, as for every frame, to the network input).

Output: ``OUT_DIR/<depth file stem>.png``, uint16, round(R * 65535), at the depth resolution.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt
import yaml
from PIL import Image

from glareguard.errors import RecordingError
from glareguard.recording.tum import check_depth_mode
from glareguard.services.reliability.estimator import ReliabilityEstimator

F32 = npt.NDArray[np.float32]


def read_list(path: Path) -> list[tuple[float, str]]:
    """A TUM ``timestamp filename`` list (comments and blank lines skipped)."""
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise RecordingError(f"cannot read {path}: {exc.strerror or exc}") from exc
    out = []
    for n, line in enumerate(lines, 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.split()
        if len(parts) < 2:
            raise RecordingError(f"{path}:{n}: expected 'timestamp filename', got {line!r}")
        try:
            out.append((float(parts[0]), parts[1]))
        except ValueError as exc:
            raise RecordingError(f"{path}:{n}: bad timestamp {parts[0]!r}") from exc
    return out


def depth_scale_of(dataset: Path) -> tuple[float, bool]:
    """(depth PNG units per metre, whether camera.yaml stated it)."""
    path = dataset / "camera.yaml"
    if not path.exists():
        return 1000.0, False
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise RecordingError(f"cannot read {path}: {exc}") from exc
    if "depth_scale" in data:
        return float(data["depth_scale"]), True
    return 1000.0, False


def load_depth(path: Path, depth_scale: float) -> npt.NDArray[np.floating]:
    """Depth in metres as stored (may contain NaN for float formats)."""
    try:
        if path.suffix == ".npy":
            arr = np.load(path)
        else:
            with Image.open(path) as im:
                if im.mode != "F":  # float32 TIFF in metres; integer images must be 16-bit
                    check_depth_mode(im, path)
                arr = np.asarray(im)
    except (OSError, ValueError) as exc:
        raise RecordingError(f"cannot read depth image {path}: {exc}") from exc
    if arr.ndim != 2:
        raise RecordingError(f"depth image {path} has shape {arr.shape}, expected (H, W)")
    out: F32 = arr.astype(np.float32)
    if np.issubdtype(arr.dtype, np.integer):
        out = (out / np.float32(depth_scale)).astype(np.float32)
    return out


def load_rgb(path: Path) -> npt.NDArray[np.uint8]:
    try:
        with Image.open(path) as im:
            return np.asarray(im.convert("RGB"), dtype=np.uint8)
    except OSError as exc:
        raise RecordingError(f"cannot read colour image {path}: {exc}") from exc


@dataclass
class ScoreReport:
    """What ``score_dataset`` did, for the command to print."""

    frames: int = 0
    written: list[Path] = field(default_factory=list)
    missing_rgb: int = 0
    nonfinite_frames: int = 0
    nonfinite_pixels: int = 0
    rgb_resized: int = 0
    depth_shape: tuple[int, int] | None = None
    shapes_seen: set[tuple[int, int]] = field(default_factory=set)
    depth_scale: float = 1000.0
    depth_scale_stated: bool = True
    mean_reliability: float = 0.0
    low_ratio: float = 0.0
    notes: list[str] = field(default_factory=list)


def _associate(
    depth: list[tuple[float, str]], rgb: list[tuple[float, str]], max_dt_s: float
) -> list[str | None]:
    if not rgb:
        return [None] * len(depth)
    ts = np.array([t for t, _ in rgb])
    out: list[str | None] = []
    for t, _ in depth:
        i = int(np.argmin(np.abs(ts - t)))
        out.append(rgb[i][1] if abs(ts[i] - t) <= max_dt_s else None)
    return out


def score_dataset(
    dataset: Path,
    out_dir: Path,
    estimator: ReliabilityEstimator,
    max_dt_s: float = 0.02,
    progress: Callable[[int, int], None] | None = None,
) -> ScoreReport:
    """Write one reliability PNG per depth frame of ``dataset`` into ``out_dir``.

    The recording (its lists and first depth frame) and the model are checked before ``out_dir`` is
    created, so a refused input leaves nothing behind. Raises ``RecordingError`` for a bad recording
    or an ``out_dir`` that cannot be created or written.
    """
    if not (dataset / "depth.txt").is_file():
        raise RecordingError(f"{dataset} is not a TUM-layout recording: depth.txt is missing")
    depth_list = read_list(dataset / "depth.txt")
    if not depth_list:
        raise RecordingError(f"{dataset / 'depth.txt'} lists no frames")
    rgb_list = read_list(dataset / "rgb.txt") if (dataset / "rgb.txt").exists() else []
    rep = ScoreReport()
    rep.depth_scale, rep.depth_scale_stated = depth_scale_of(dataset)
    if not rep.depth_scale_stated:
        rep.notes.append("camera.yaml gives no depth_scale: assumed 1000 units per metre (RealSense)")
    if not rgb_list:
        rep.notes.append("no rgb.txt: every frame scored without colour (RGB channels 0)")
    matches = _associate(depth_list, rgb_list, max_dt_s)
    load_depth(dataset / depth_list[0][1], rep.depth_scale)  # fail early on 8-bit or unreadable depth
    estimator.setup()
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RecordingError(f"cannot create output folder {out_dir}: {exc.strerror or exc}") from exc
    prev: F32 | None = None
    total_r, total_low, total_px = 0.0, 0, 0
    for k, ((_, dname), rname) in enumerate(zip(depth_list, matches, strict=True)):
        raw = load_depth(dataset / dname, rep.depth_scale)
        bad = ~np.isfinite(raw) | (raw < 0)
        if bad.any():
            rep.nonfinite_frames += 1
            rep.nonfinite_pixels += int(bad.sum())
        depth = np.where(bad, 0.0, raw).astype(np.float32)
        rep.shapes_seen.add((depth.shape[0], depth.shape[1]))
        rgb = None
        if rname is None:
            rep.missing_rgb += 1
        else:
            rpath = dataset / rname
            if rpath.exists():
                rgb = load_rgb(rpath)
                if rgb.shape[:2] != depth.shape:
                    rep.rgb_resized += 1
            else:
                rep.missing_rgb += 1
        if prev is not None and prev.shape != depth.shape:
            prev = None
        r = estimator.predict(rgb, depth, prev)
        prev = depth
        png = np.clip(np.rint(r * 65535.0), 0, 65535).astype(np.uint16)
        target = out_dir / (Path(dname).stem + ".png")
        try:
            Image.fromarray(png).save(target)
        except OSError as exc:
            raise RecordingError(f"cannot write reliability map {target}: {exc.strerror or exc}") from exc
        rep.written.append(target)
        rep.frames += 1
        total_r += float(r.sum())
        total_low += int((r < estimator.tau_r).sum())
        total_px += r.size
        if progress is not None:
            progress(k + 1, len(depth_list))
    rep.mean_reliability = total_r / max(total_px, 1)
    rep.low_ratio = total_low / max(total_px, 1)
    if rep.missing_rgb:
        rep.notes.append(f"{rep.missing_rgb} depth frames had no colour frame: scored with RGB channels 0")
    if rep.nonfinite_frames:
        rep.notes.append(
            f"{rep.nonfinite_frames} frames held {rep.nonfinite_pixels} NaN/inf/negative depth pixels: treated as holes"
        )
    if rep.rgb_resized:
        rep.notes.append(
            f"{rep.rgb_resized} colour frames differ in resolution from depth: resized separately"
        )
    if len(rep.shapes_seen) > 1:
        rep.notes.append(f"depth resolutions vary: {sorted(rep.shapes_seen)}; each output matches its frame")
    return rep
