"""The training corpus: simulated sequences across all scenes and glare levels, split by sequence.

Sequences come in blocks of three laid out as a Latin square (block b gives scene i the level
(b + i) mod 3), so every block holds each scene and each level once. Whole blocks are assigned to
test / val / train (about 15 / 15 / 70 %), hence every split contains every scene and every level, and
no trajectory appears in two splits. ``splits.json`` is written last: a corpus without it is unfinished.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from glareguard.camera import D435_848x480, Intrinsics
from glareguard.errors import InputError, RecordingError
from glareguard.sim.corruption.profile import GLARE_LEVELS
from glareguard.sim.scenes import SCENES
from glareguard.sim.sequence import record_sequence


@dataclass(frozen=True)
class CorpusEntry:
    name: str
    scene: str
    glare: str
    seed: int
    split: str


def plan_corpus(n_sequences: int, seed: int = 0) -> list[CorpusEntry]:
    """The sequences of a corpus and their splits; needs at least 9 sequences (3 per split)."""
    if n_sequences < 9:
        raise InputError(
            f"sequences must be >= 9 so that every split holds every scene and level, got {n_sequences}"
        )
    if seed < 0:
        raise InputError(f"seed must be >= 0, got {seed}")
    n_blocks = n_sequences // 3
    n_eval = max(1, round(0.15 * n_blocks))
    rng = np.random.default_rng([seed, 3])
    order = rng.permutation(n_blocks)
    split_of_block = {
        int(b): ("test" if k < n_eval else "val" if k < 2 * n_eval else "train") for k, b in enumerate(order)
    }
    entries = []
    for j in range(n_sequences):
        b, i = divmod(j, 3)
        scene = SCENES[i]
        glare = GLARE_LEVELS[(b + i) % 3] if b < n_blocks else GLARE_LEVELS[(j * 2) % 3]
        split = split_of_block.get(b, "train")
        s = seed * 100003 + j
        entries.append(CorpusEntry(f"seq_{j:04d}_{scene}_{glare}", scene, glare, s, split))
    return entries


def _bind(
    progress: Callable[[CorpusEntry, int], None] | None, e: CorpusEntry
) -> Callable[[int], None] | None:
    if progress is None:
        return None
    cb = progress

    def call(i: int) -> None:
        cb(e, i)

    return call


def write_corpus(
    out: Path,
    n_sequences: int,
    n_frames: int,
    seed: int = 0,
    intrinsics: Intrinsics = D435_848x480,
    overwrite: bool = False,
    progress: Callable[[CorpusEntry, int], None] | None = None,
) -> Path:
    """Write the corpus under ``out`` (one TUM recording per sequence, then ``splits.json``)."""
    if n_frames < 1:
        raise InputError(f"frames must be >= 1, got {n_frames}")
    entries = plan_corpus(n_sequences, seed)
    if (out / "splits.json").exists() and not overwrite:
        raise RecordingError(f"corpus {out} already exists (splits.json present; use overwrite)")
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / "splits.json").unlink(missing_ok=True)
    except OSError as exc:
        raise RecordingError(f"cannot write corpus folder {out}: {exc.strerror or exc}") from exc
    for e in entries:
        record_sequence(
            out / e.name,
            e.scene,
            e.glare,
            n_frames,
            seed=e.seed,
            intrinsics=intrinsics,
            overwrite=True,
            progress=_bind(progress, e),
        )
    splits: dict[str, object] = {
        name: [e.name for e in entries if e.split == name] for name in ("train", "val", "test")
    }
    splits["sequences"] = {
        e.name: {"scene": e.scene, "glare": e.glare, "seed": e.seed, "split": e.split} for e in entries
    }
    splits["frames_per_sequence"] = n_frames
    splits["seed"] = seed
    tmp = out / f".splits.json.partial-{os.getpid()}"
    tmp.write_text(json.dumps(splits, indent=2), encoding="utf-8")
    tmp.rename(out / "splits.json")
    return out
