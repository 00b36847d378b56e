"""DRM-Net training loop (Section IV.D): Adam, cosine lr, batch 8, horizontal flips, masked L1 (Eq. 2).

The corpus is a folder of TUM-layout recordings with ``splits.json`` (``{"train": [...], "val": [...],
"test": [...]}``: a sequence-level split). Every sequence is cached first (``cache.py``: inputs at
320x240, multi-view D*, targets). Training samples random frames (optionally random crops whose sides
are multiples of 16) from the training sequences; each epoch ends with a validation pass over full
320x240 frames of the validation sequences outside ``truth_scenes``, which picks tau_R by the best F1
of 1 - R for corrupted pixels and keeps the best checkpoint by validation AUPRC. ``last.pt`` is
written every epoch and ``--resume`` continues from it (model, optimiser, scheduler and random state).
"""

from __future__ import annotations

import json
import random
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Protocol

import numpy as np
import numpy.typing as npt
import torch
from pydantic import BaseModel, ConfigDict, Field
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from glareguard.errors import ConfigError
from glareguard.reference.multiview import MultiViewSettings
from glareguard.services.reliability.estimator import preprocess
from glareguard.services.reliability.model_file import ModelMetadata
from glareguard.sim.tabletop import TABLETOP
from glareguard.training.cache import (
    CachedSequence,
    build_cache,
    cache_is_current,
    list_sequences,
    load_sequence,
    open_cache,
    read_splits,
)
from glareguard.training.model import DRMNet
from glareguard.training.scoring import ReliabilityScores, score_reliability

F32 = npt.NDArray[np.float32]


class TrainSettings(BaseModel):
    """Everything ``glareguard train`` needs; the defaults are the paper's except the budget knobs."""

    model_config = ConfigDict(extra="forbid")

    corpus: Path
    out_dir: Path = Path("runs/drm_net")
    cache_dir: Path | None = None  # default: <corpus>/.cache
    epochs: int = Field(default=60, ge=1)
    steps_per_epoch: int | None = Field(default=None, ge=1, description="None: one pass over the frames")
    batch_size: int = Field(default=8, ge=1)
    lr: float = 1e-3
    lr_min: float = 1e-5
    weight_decay: float = 1e-4
    betas: tuple[float, float] = (0.9, 0.999)
    input_hw: tuple[int, int] = (240, 320)  # network input (the cache resolution), multiples of 16
    crop_hw: tuple[int, int] | None = None  # e.g. (128, 160): random crops, multiples of 16
    max_train_frames: int | None = Field(default=None, ge=1, description="frames per training sequence")
    max_val_frames: int = Field(default=200, ge=1)
    in_channels: int = Field(default=5, ge=4, le=5)
    target: Literal["soft", "binary"] = "soft"
    reference: Literal["multiview", "temporal", "truth"] = "multiview"
    # Recordings whose info.yaml names one of these scenes are labelled by their clean depth instead:
    # see-through depth is consistent across views, so no multi-view reference calls it wrong
    # (docs/model.md, "Table-top scenes"). Only simulated recordings carry clean depth.
    truth_scenes: tuple[str, ...] = (TABLETOP,)
    multiview: MultiViewSettings = MultiViewSettings()
    seed: int = 0
    threads: int = Field(default=2, ge=1)
    device: str = "auto"
    model_id: str = "drm_net"
    depth_norm_m: float = 5.0
    depth_clip_m: float = 10.0


def sequence_reference(path: Path, settings: TrainSettings) -> Literal["multiview", "temporal", "truth"]:
    """The reference that labels the recording at ``path``: ``truth`` when its ``info.yaml`` names one
    of ``settings.truth_scenes``, else ``settings.reference``."""
    from glareguard.recording import read_info

    if settings.truth_scenes and read_info(path).get("scene") in settings.truth_scenes:
        return "truth"
    return settings.reference


def selection_names(settings: TrainSettings, names: list[str]) -> list[str]:
    """The validation sequences that pick tau_R and the best checkpoint: those outside
    ``truth_scenes`` (tau_R is the threshold fusion applies to navigation frames), or all of them when
    none is outside."""
    paths = list_sequences(settings.corpus, names)
    nav = [p.name for p in paths if sequence_reference(p, settings) == settings.reference]
    return nav or [p.name for p in paths]


def prepare_cache(
    corpus: Path, names: list[str], settings: TrainSettings, progress: Progress | None = None
) -> list[CachedSequence]:
    """Build (or reuse) the cache of every named sequence and open it."""
    cache_dir = settings.cache_dir or corpus / ".cache"
    out = []
    for path in list_sequences(corpus, names):
        reference = sequence_reference(path, settings)
        tag = f"{reference}-{settings.target}"
        cpath = cache_dir / tag / path.name
        if not cache_is_current(cpath, reference, settings.target):
            seq = load_sequence(path)
            task = (
                progress.add_task(f"reference {path.name}", total=len(seq.depth_m), info="")
                if progress
                else None
            )

            def tick(n: int, task: Any = task) -> None:
                if progress is not None and task is not None:
                    progress.advance(task, n)

            build_cache(
                seq,
                cache_dir / tag,
                height=settings.input_hw[0],
                width=settings.input_hw[1],
                reference=reference,
                target=settings.target,
                multiview=settings.multiview,
                progress=tick,
            )
            if progress is not None and task is not None:
                progress.remove_task(task)
        out.append(open_cache(cpath))
    return out


def model_metadata(settings: TrainSettings) -> ModelMetadata:
    return ModelMetadata(
        model_id=settings.model_id,
        in_channels=settings.in_channels,
        input_height=settings.input_hw[0],
        input_width=settings.input_hw[1],
        depth_norm_m=settings.depth_norm_m,
        depth_clip_m=settings.depth_clip_m,
    )


def frame_input(seq: CachedSequence, i: int, meta: ModelMetadata) -> F32:
    """Network input (C, h, w) for frame ``i``: the same ``preprocess`` inference uses."""
    prev = np.asarray(seq.depth[i - 1]) if i > 0 else None
    batch = preprocess(np.asarray(seq.rgb[i]), np.asarray(seq.depth[i]), prev, meta)
    out: F32 = batch[0]
    return out


class BatchShape(Protocol):
    """What ``sample_batch`` reads of a run's settings (``TrainSettings``, ``FinetuneSettings``)."""

    @property
    def batch_size(self) -> int: ...

    @property
    def crop_hw(self) -> tuple[int, int] | None: ...


@dataclass
class _Batch:
    x: torch.Tensor
    target: torch.Tensor
    weight: torch.Tensor


def sample_batch(
    seqs: list[CachedSequence],
    frames: list[tuple[int, int]],
    settings: BatchShape,
    meta: ModelMetadata,
    rng: np.random.Generator,
) -> _Batch:
    """Random frames, random crop (if set) and random horizontal flip: the only augmentation."""
    xs, ts, ws = [], [], []
    for k in rng.integers(0, len(frames), size=settings.batch_size):
        s, i = frames[int(k)]
        seq = seqs[s]
        x = frame_input(seq, i, meta)
        t = np.asarray(seq.target[i], dtype=np.float32)
        w = np.asarray(seq.weight[i], dtype=np.float32)
        if settings.crop_hw is not None:
            ch, cw = settings.crop_hw
            r0 = int(rng.integers(0, x.shape[1] - ch + 1))
            c0 = int(rng.integers(0, x.shape[2] - cw + 1))
            x, t, w = (
                x[:, r0 : r0 + ch, c0 : c0 + cw],
                t[r0 : r0 + ch, c0 : c0 + cw],
                w[r0 : r0 + ch, c0 : c0 + cw],
            )
        if rng.random() < 0.5:
            x, t, w = x[:, :, ::-1], t[:, ::-1], w[:, ::-1]
        xs.append(np.ascontiguousarray(x))
        ts.append(np.ascontiguousarray(t))
        ws.append(np.ascontiguousarray(w))
    return _Batch(
        torch.from_numpy(np.stack(xs)),
        torch.from_numpy(np.stack(ts))[:, None],
        torch.from_numpy(np.stack(ws))[:, None],
    )


def masked_l1(pred: torch.Tensor, target: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """Eq. 2 over the labelled pixels: sum(w |R - R*|) / sum(w)."""
    return (weight * (pred - target).abs()).sum() / weight.sum().clamp_min(1.0)


def validation_frames(seqs: list[CachedSequence], limit: int) -> list[tuple[int, int]]:
    """Evenly spread (sequence, frame) pairs, at most ``limit``."""
    allf = [(s, i) for s, seq in enumerate(seqs) for i in range(len(seq))]
    if len(allf) <= limit:
        return allf
    idx = np.linspace(0, len(allf) - 1, limit).round().astype(int)
    return [allf[int(i)] for i in idx]


def predict_frames(
    model: DRMNet,
    seqs: list[CachedSequence],
    frames: list[tuple[int, int]],
    meta: ModelMetadata,
    device: torch.device,
) -> list[F32]:
    """Eval-mode reliability (h, w) for each (sequence, frame)."""
    model.eval()
    out = []
    with torch.no_grad():
        for s, i in frames:
            x = torch.from_numpy(frame_input(seqs[s], i, meta))[None].to(device)
            out.append(model(x)[0, 0].cpu().numpy().astype(np.float32))
    model.train()
    return out


def evaluate(
    model: DRMNet,
    seqs: list[CachedSequence],
    frames: list[tuple[int, int]],
    meta: ModelMetadata,
    device: torch.device,
) -> tuple[ReliabilityScores, str]:
    """AUPRC / best F1 of 1 - R; labels from depth_gt when cached, else from the reference targets."""
    preds = predict_frames(model, seqs, frames, meta, device)
    use_gt = all(seqs[s].corrupt is not None for s, _ in frames)
    rs, ys = [], []
    for (s, i), r in zip(frames, preds, strict=True):
        seq = seqs[s]
        if use_gt:
            assert seq.corrupt is not None and seq.eval_mask is not None
            m = np.asarray(seq.eval_mask[i]) > 0
            y = np.asarray(seq.corrupt[i]) > 0
        else:
            m = np.asarray(seq.weight[i]) > 0
            y = np.asarray(seq.target[i]) < 0.5
        rs.append(r[m][::3])
        ys.append(y[m][::3])
    label = "depth_gt" if use_gt else "reference target < 0.5"
    return score_reliability(np.concatenate(rs), np.concatenate(ys)), label


def pick_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        return torch.device(name)
    except RuntimeError as exc:
        raise ConfigError(f"unknown torch device {name!r}") from exc


def seed_everything(seed: int) -> None:
    random.seed(seed)
    torch.manual_seed(seed)


@dataclass
class TrainResult:
    """Where the run left its files and what validation measured."""

    best_checkpoint: Path
    val: ReliabilityScores
    val_label: str
    epochs_run: int
    seconds: float
    train_frames: int
    val_frames: int


def train(settings: TrainSettings, resume: bool = False, console: Any = None) -> TrainResult:
    """Train DRM-Net as configured; writes ``last.pt``, ``best.pt`` and ``history.json`` to out_dir."""
    torch.set_num_threads(settings.threads)
    seed_everything(settings.seed)
    for name, hw in (("input_hw", settings.input_hw), ("crop_hw", settings.crop_hw)):
        if hw is not None and (hw[0] % 16 or hw[1] % 16 or min(hw) <= 0):
            raise ConfigError(f"{name} {hw} must be positive multiples of 16")
    if settings.crop_hw is not None and (
        settings.crop_hw[0] > settings.input_hw[0] or settings.crop_hw[1] > settings.input_hw[1]
    ):
        raise ConfigError(f"crop_hw {settings.crop_hw} is larger than input_hw {settings.input_hw}")
    splits = read_splits(settings.corpus)
    device = pick_device(settings.device)
    meta = model_metadata(settings)
    out = settings.out_dir
    out.mkdir(parents=True, exist_ok=True)
    columns = (
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[info]}"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
    )
    t_start = time.perf_counter()
    with Progress(*columns, console=console, transient=False) as progress:
        train_seqs = prepare_cache(settings.corpus, splits["train"], settings, progress)
        val_seqs = prepare_cache(
            settings.corpus, selection_names(settings, splits["val"]), settings, progress
        )
        frames = [
            (s, i)
            for s, seq in enumerate(train_seqs)
            for i in range(
                len(seq) if settings.max_train_frames is None else min(len(seq), settings.max_train_frames)
            )
        ]
        val_frames = validation_frames(val_seqs, settings.max_val_frames)
        steps = settings.steps_per_epoch or max(1, len(frames) // settings.batch_size)
        model = DRMNet(settings.in_channels).to(device)
        opt = torch.optim.Adam(
            model.parameters(), lr=settings.lr, betas=settings.betas, weight_decay=settings.weight_decay
        )
        sched = torch.optim.lr_scheduler.CosineAnnealingLR(
            opt, T_max=settings.epochs * steps, eta_min=settings.lr_min
        )
        rng = np.random.default_rng(settings.seed)
        start_epoch, best_ap, history = 0, -1.0, []
        last_path, best_path = out / "last.pt", out / "best.pt"
        if resume and last_path.exists():
            ck = torch.load(last_path, map_location=device, weights_only=False)
            model.load_state_dict(ck["model"])
            opt.load_state_dict(ck["optimizer"])
            sched.load_state_dict(ck["scheduler"])
            rng.bit_generator.state = ck["rng"]
            torch.set_rng_state(ck["torch_rng"])
            start_epoch, best_ap, history = ck["epoch"], ck["best_ap"], ck["history"]
        task = progress.add_task(
            "train", total=settings.epochs * steps, completed=start_epoch * steps, info=""
        )
        scores: ReliabilityScores | None = None
        label = ""
        model.train()
        for epoch in range(start_epoch, settings.epochs):
            running = 0.0
            for step in range(steps):
                b = sample_batch(train_seqs, frames, settings, meta, rng)
                pred = model(b.x.to(device))
                loss = masked_l1(pred, b.target.to(device), b.weight.to(device))
                opt.zero_grad(set_to_none=True)
                loss.backward()  # type: ignore[no-untyped-call]
                opt.step()
                sched.step()
                running += float(loss.detach())
                progress.update(task, advance=1, info=f"epoch {epoch + 1} loss {running / (step + 1):.4f}")
            scores, label = evaluate(model, val_seqs, val_frames, meta, device)
            history.append(
                {
                    "epoch": epoch + 1,
                    "train_loss": running / steps,
                    "val_auprc": scores.auprc,
                    "val_best_f1": scores.best_f1,
                    "val_tau_r": scores.tau_r,
                    "lr": sched.get_last_lr()[0],
                }
            )
            progress.update(
                task, info=f"epoch {epoch + 1} val AUPRC {scores.auprc:.3f} F1 {scores.best_f1:.3f}"
            )
            state = {
                "model": model.state_dict(),
                "optimizer": opt.state_dict(),
                "scheduler": sched.state_dict(),
                "rng": rng.bit_generator.state,
                "torch_rng": torch.get_rng_state(),
                "epoch": epoch + 1,
                "best_ap": max(best_ap, scores.auprc),
                "history": history,
                "settings": settings.model_dump(mode="json"),
                "val": scores.__dict__,
                "val_label": label,
            }
            if scores.auprc > best_ap or not best_path.exists():
                best_ap = scores.auprc
                torch.save(state, best_path)
            torch.save(state, last_path)
            (out / "history.json").write_text(json.dumps(history, indent=2) + "\n", encoding="utf-8")
    best = torch.load(best_path, map_location="cpu", weights_only=False)
    val = ReliabilityScores(**best["val"])
    return TrainResult(
        best_checkpoint=best_path,
        val=val,
        val_label=best["val_label"],
        epochs_run=len(history),
        seconds=time.perf_counter() - t_start,
        train_frames=len(frames),
        val_frames=len(val_frames),
    )


def load_checkpoint(path: Path) -> tuple[DRMNet, dict[str, Any]]:
    """Model (eval mode) and the checkpoint dictionary."""
    try:
        ck = torch.load(path, map_location="cpu", weights_only=False)
    except (OSError, RuntimeError) as exc:
        raise ConfigError(f"cannot read checkpoint {path}: {exc}") from exc
    settings = ck.get("settings", {})
    model = DRMNet(int(settings.get("in_channels", 5)))
    model.load_state_dict(ck["model"])
    model.eval()
    return model, ck
