"""Per-sequence training cache: inputs at the network resolution, reference depth and targets.

Pure numpy (no torch). Reference depth D* needs only recorded depth and poses; ground-truth depth, when
a recording has one, is cached separately as an *evaluation* label and reaches the targets only when
the reference kind ``truth`` asks for it.

Layout of one cached sequence ``<cache>/<name>/``:

| file | array |
|---|---|
| ``rgb.npy`` | uint8 (N, h, w, 3), zeros where the recording has no colour frame |
| ``depth.npy`` | float32 (N, h, w) metres, nearest-resized, 0 = hole |
| ``target.npy`` | float32 (N, h, w) soft target R* (Eq. 1), or the binary target |
| ``weight.npy`` | uint8 (N, h, w) 1 where labelled (holes, or valid depth with a reference) |
| ``corrupt.npy`` | uint8 (N, h, w) evaluation label from depth_gt (only when the recording has it) |
| ``eval_mask.npy`` | uint8 (N, h, w) pixels the evaluation label is defined on |
| ``meta.json`` | reference kind, target kind, settings, frame count |

Reference kinds: ``multiview`` (the paper's D*), ``temporal`` (the 5-frame filter it argues against) and
``truth`` (the simulator's clean depth used as D*: a labelled pre-training option for simulated corpora
only, never for a user's recording).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from glareguard.camera import Intrinsics
from glareguard.errors import InputError, RecordingError
from glareguard.reference.multiview import MultiViewSettings, below_floor, multiview_reference
from glareguard.reference.sigma import SigmaModel
from glareguard.reference.targets import binary_target, soft_target, target_weight
from glareguard.reference.temporal import TemporalSettings, temporal_reference
from glareguard.services.reliability.resize import resize_bilinear, resize_nearest

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]
ReferenceKind = Literal["multiview", "temporal", "truth"]
TargetKind = Literal["soft", "binary"]
CACHE_VERSION = 1


def corrupted_label(depth_m: F32, depth_gt_m: F32) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
    """Evaluation label from clean depth: ``(corrupted, evaluable)``, as ``glareguard.metrics`` defines it
    (evaluable: clean depth in [0.17, 10] m; corrupted: a hole or |D - D_gt| > max(5 cm, 5 % D_gt))."""
    from glareguard.metrics import corrupted_mask

    return corrupted_mask(depth_m, depth_gt_m)


@dataclass(frozen=True)
class SequenceArrays:
    """A whole recording in memory at native resolution (what ``build_cache`` consumes)."""

    name: str
    intrinsics: Intrinsics
    depth_m: list[F32]
    poses: list[F64]
    rgb: list[npt.NDArray[np.uint8] | None]
    depth_gt_m: list[F32] | None


def load_sequence(path: Path) -> SequenceArrays:
    """Read a TUM-layout recording with ``glareguard.recording``; poses are required for D*."""
    from glareguard.recording import read_recording

    rec = read_recording(path)
    depths: list[F32] = []
    poses: list[F64] = []
    rgbs: list[npt.NDArray[np.uint8] | None] = []
    gts: list[F32] = []
    has_gt = True
    for i in range(len(rec)):
        fr = rec.frame(i)
        if fr.T_world_camera is None:
            raise RecordingError(f"{path}: frame {i} has no pose in groundtruth.txt; D* needs poses")
        d = np.nan_to_num(np.asarray(fr.depth_m, dtype=np.float32), nan=0.0, posinf=0.0, neginf=0.0)
        depths.append(np.maximum(d, 0.0))
        poses.append(np.asarray(fr.T_world_camera, dtype=np.float64))
        rgbs.append(fr.rgb)
        if fr.depth_gt_m is None:
            has_gt = False
        else:
            gts.append(np.asarray(fr.depth_gt_m, dtype=np.float32))
    return SequenceArrays(path.name, rec.intrinsics, depths, poses, rgbs, gts if has_gt else None)


def build_cache(
    seq: SequenceArrays,
    out_dir: Path,
    height: int = 240,
    width: int = 320,
    reference: ReferenceKind = "multiview",
    target: TargetKind = "soft",
    multiview: MultiViewSettings | None = None,
    temporal: TemporalSettings | None = None,
    sigma: SigmaModel | None = None,
    progress: Callable[[int], None] | None = None,
) -> Path:
    """Downsample a sequence, compute D* and targets for every frame and write the cache folder."""
    n = len(seq.depth_m)
    if n == 0 or len(seq.poses) != n or len(seq.rgb) != n:
        raise InputError(f"sequence {seq.name}: {n} depth, {len(seq.poses)} poses, {len(seq.rgb)} rgb frames")
    mv = multiview or MultiViewSettings()
    sig = sigma or mv.sigma
    small_k = seq.intrinsics.scaled(width, height)
    depth = np.stack([resize_nearest(d, height, width) for d in seq.depth_m]).astype(np.float32)
    rgb = np.zeros((n, height, width, 3), dtype=np.uint8)
    for i, im in enumerate(seq.rgb):
        if im is not None:
            rgb[i] = np.clip(np.rint(resize_bilinear(im, height, width)), 0, 255).astype(np.uint8)
    tgt = np.zeros((n, height, width), dtype=np.float32)
    wgt = np.zeros((n, height, width), dtype=np.uint8)
    depth_list = list(depth)
    gts = seq.depth_gt_m
    if reference == "truth" and gts is None:
        raise InputError(
            f"sequence {seq.name}: reference 'truth' needs clean depth (depth_gt/), which only simulated "
            "recordings have; use the multi-view reference"
        )
    # evaluation labels from the clean depth, when the recording has it (and D* from it for 'truth')
    corrupt = defined = None
    if gts is not None:
        corrupt = np.zeros((n, height, width), dtype=np.uint8)
        defined = np.zeros((n, height, width), dtype=np.uint8)
    tf = temporal or TemporalSettings(past_frames=4, future_frames=4)
    for i in range(n):
        gt = None if gts is None else resize_nearest(gts[i], height, width).astype(np.float32)
        if reference == "truth":
            # simulator pre-training only: the clean depth names the glass pane itself, which the
            # multi-view vote cannot (every view sees through it alike); see docs/model.md
            assert gt is not None
            ref = gt
        elif reference == "multiview":
            ref = multiview_reference(depth_list, seq.poses, i, small_k, mv)
        else:
            ref = temporal_reference(depth_list, i, tf)
        tgt[i] = soft_target(depth[i], ref, sig) if target == "soft" else binary_target(depth[i], ref, sig)
        wgt[i] = target_weight(depth[i], ref).astype(np.uint8)
        # a measurement below the floor is impossible geometry: unreliable even without a reference
        impossible = below_floor(depth[i], seq.poses[i], small_k, mv)
        tgt[i][impossible] = 0.0
        wgt[i][impossible] = 1
        if gt is not None and corrupt is not None and defined is not None:
            corrupt[i], defined[i] = corrupted_label(depth[i], gt)
        if progress is not None:
            progress(1)
    out = out_dir / seq.name
    out.mkdir(parents=True, exist_ok=True)
    np.save(out / "rgb.npy", rgb)
    np.save(out / "depth.npy", depth)
    np.save(out / "target.npy", tgt)
    np.save(out / "weight.npy", wgt)
    if corrupt is not None and defined is not None:
        np.save(out / "corrupt.npy", corrupt)
        np.save(out / "eval_mask.npy", defined)
    meta = {
        "version": CACHE_VERSION,
        "frames": n,
        "height": height,
        "width": width,
        "reference": reference,
        "target": target,
        "multiview": mv.model_dump(),
        "sigma": sig.model_dump(),
        "has_eval_labels": seq.depth_gt_m is not None,
    }
    (out / "meta.json").write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")
    return out


@dataclass
class CachedSequence:
    """A cached sequence opened with memory maps."""

    name: str
    rgb: npt.NDArray[np.uint8]
    depth: F32
    target: F32
    weight: npt.NDArray[np.uint8]
    corrupt: npt.NDArray[np.uint8] | None
    eval_mask: npt.NDArray[np.uint8] | None
    meta: dict[str, object]

    def __len__(self) -> int:
        return int(self.depth.shape[0])


def open_cache(path: Path) -> CachedSequence:
    """Open a folder written by ``build_cache``."""
    try:
        meta = json.loads((path / "meta.json").read_text(encoding="utf-8"))

        def load(key: str) -> Any:
            return np.load(path / f"{key}.npy", mmap_mode="r")

        def maybe(key: str) -> Any:
            return load(key) if (path / f"{key}.npy").exists() else None

        return CachedSequence(
            name=path.name,
            rgb=load("rgb"),
            depth=load("depth"),
            target=load("target"),
            weight=load("weight"),
            corrupt=maybe("corrupt"),
            eval_mask=maybe("eval_mask"),
            meta=meta,
        )
    except (OSError, ValueError) as exc:
        raise RecordingError(f"training cache {path} is missing or unreadable: {exc}") from exc


def cache_is_current(path: Path, reference: ReferenceKind, target: TargetKind) -> bool:
    """True when ``path`` holds a complete cache of the requested kind."""
    try:
        meta = json.loads((path / "meta.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return bool(
        meta.get("version") == CACHE_VERSION
        and meta.get("reference") == reference
        and meta.get("target") == target
    )


def list_sequences(corpus: Path, names: Sequence[str]) -> list[Path]:
    """Existing sequence folders of ``corpus`` for ``names`` (RecordingError naming the missing one)."""
    out = []
    for n in names:
        p = corpus / n
        if not p.is_dir():
            raise RecordingError(f"sequence {n!r} listed in splits.json is not a folder of {corpus}")
        out.append(p)
    return out


def read_splits(corpus: Path) -> dict[str, list[str]]:
    """``splits.json`` of a corpus: lists of sequence folder names for train / val / test."""
    path = corpus / "splits.json"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise RecordingError(f"corpus {corpus} has no readable splits.json: {exc}") from exc
    if "val" not in data and "validation" in data:
        data["val"] = data["validation"]
    for key in ("train", "val"):
        if not isinstance(data.get(key), list) or not data[key]:
            raise RecordingError(f"{path}: {key!r} must be a non-empty list of sequence names")
    return {k: [str(x) for x in data.get(k, [])] for k in ("train", "val", "test")}
