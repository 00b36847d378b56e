"""Fine-tuning DRM-Net on a user's own posed recordings (``glareguard train --init MODEL RECORDING...``).

Rules:

- **Init.** From an exported ONNX file (the shipped ``drm_net.onnx``) or from a checkpoint written by
  ``glareguard train``. The ONNX graph has batch norm folded into the convolutions, so its weights map
  back onto ``DRMNet`` exactly with batch norm set to the identity (scale 1, mean 0, variance 1) and the
  folded bias as the batch-norm shift; the decoder's split convolutions are concatenated back. The
  mapping is checked: the re-folded model must reproduce the ONNX file's output (``ModelError``
  otherwise).
- **Frozen batch-norm statistics.** Batch norm runs in eval mode while fine-tuning (its scale and
  shift still learn): the ONNX init carries no statistics, and batches of crops from a few frames of
  one recording would give noisy ones. The network is then a plain convolution stack, which is also
  what is exported.
- **Time split.** Each recording is split by time, never by random frames: the first frames train,
  the last ``heldout_fraction`` are held out, and ``gap_frames`` between them (default: the reference
  buffer's reach, ``max(past, future) x stride`` frames) are used by neither. The multi-view reference
  of each part is computed from that part's frames alone, so no held-out depth reaches a training
  target and no training frame votes on a held-out label.
- **Before / after.** Both models (the init, exported through the same path when it is a checkpoint,
  and the fine-tuned export) are scored on the held-out frames through ``ReliabilityEstimator`` (ONNX
  Runtime, native resolution in, previous frame as at run time), their R sampled (nearest) onto the
  reference's grid. Labels: the multi-view reference of the held-out part (what a user has: unreliable
  where R* < 0.5, over the labelled pixels) and, where the recording has ``depth_gt/`` (simulated
  recordings), the clean depth (``glareguard.metrics.corrupted_mask``); each also without holes.
- **tau_R** of the fine-tuned model is the best-F1 threshold on the *training* part's reference
  labels; the held-out frames pick nothing.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import torch
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from torch import nn

from glareguard import metrics
from glareguard.errors import ConfigError, ModelError, RecordingError
from glareguard.services.reliability.estimator import ReliabilityEstimator
from glareguard.services.reliability.model_file import (
    ModelMetadata,
    file_sha256,
    read_metadata,
    write_metadata,
)
from glareguard.services.reliability.resize import resize_bilinear, resize_nearest
from glareguard.training.cache import CachedSequence, SequenceArrays, build_cache, open_cache
from glareguard.training.finetune_plan import FinetuneSettings, TimeSplit, plan_finetune
from glareguard.training.model import DWPW, ConvBNReLU, DRMNet, fold_for_inference
from glareguard.training.scoring import f1_at, score_reliability
from glareguard.training.train import (
    masked_l1,
    pick_device,
    predict_frames,
    sample_batch,
    seed_everything,
    validation_frames,
)

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]
INIT_KINDS = ("onnx", "checkpoint")


def _clean_depth(depth_m: F32) -> F32:
    d = np.nan_to_num(np.asarray(depth_m, dtype=np.float32), nan=0.0, posinf=0.0, neginf=0.0)
    out: F32 = np.maximum(d, 0.0)
    return out


def load_part(rec: Any, frames: range, name: str, height: int, width: int) -> SequenceArrays:
    """Frames ``frames`` of ``rec`` already at the cache resolution (``build_cache``'s own resizes are
    then the identity, so the cache is the same as from native frames, in a fraction of the memory)."""
    k = rec.intrinsics.scaled(width, height)
    depths: list[F32] = []
    poses: list[F64] = []
    rgbs: list[npt.NDArray[np.uint8] | None] = []
    gts: list[F32] = []
    for i in frames:
        fr = rec.frame(i)
        if fr.T_world_camera is None:
            raise RecordingError(f"{rec.path}: frame {i} has no pose in groundtruth.txt; D* needs poses")
        depths.append(np.asarray(resize_nearest(_clean_depth(fr.depth_m), height, width), dtype=np.float32))
        poses.append(np.asarray(fr.T_world_camera, dtype=np.float64))
        rgbs.append(
            None
            if fr.rgb is None
            else np.clip(np.rint(resize_bilinear(fr.rgb, height, width)), 0, 255).astype(np.uint8)
        )
        if fr.depth_gt_m is not None:
            gts.append(np.asarray(resize_nearest(fr.depth_gt_m, height, width), dtype=np.float32))
    has_gt = len(gts) == len(depths)
    return SequenceArrays(name, k, depths, poses, rgbs, gts if has_gt else None)


# --- the init model ----------------------------------------------------------------------------


@dataclass
class InitModel:
    """A DRM-Net to start from, with the preprocessing constants it was trained with."""

    model: DRMNet
    meta: ModelMetadata
    kind: str
    path: Path


def _set_block(block: nn.Module, weight: torch.Tensor, bias: torch.Tensor) -> None:
    """Conv + batch norm that compute exactly ``conv(x, weight) + bias`` in eval mode."""
    assert isinstance(block, ConvBNReLU)
    conv, bn = block[0], block[1]
    assert isinstance(conv, nn.Conv2d) and isinstance(bn, nn.BatchNorm2d)
    assert bn.running_mean is not None and bn.running_var is not None
    if tuple(conv.weight.shape) != tuple(weight.shape) or bn.bias.shape != bias.shape:
        raise ModelError(
            f"ONNX weight of shape {tuple(weight.shape)} does not fit DRM-Net's {tuple(conv.weight.shape)}"
        )
    with torch.no_grad():
        conv.weight.copy_(weight)
        bn.running_mean.zero_()
        bn.running_var.fill_(1.0)
        # eval-mode batch norm divides by sqrt(var + eps): this scale cancels it
        bn.weight.fill_(float(np.sqrt(1.0 + bn.eps)))
        bn.bias.copy_(bias)


def drmnet_from_onnx(path: Path) -> DRMNet:
    """The ``DRMNet`` whose folded export is the graph in ``path`` (``ModelError`` when it is not one)."""
    import onnx
    from onnx import numpy_helper

    try:
        proto = onnx.load(str(path))
    except Exception as exc:  # onnx raises DecodeError and others on a broken file
        raise ModelError(f"cannot read ONNX model {path}: {exc}") from exc
    init = {i.name: i for i in proto.graph.initializer}
    # Conv nodes are named after the module that made them ("/encoder.0/dw/Conv"); their inputs, not
    # the initializer names, are followed because the exporter shares identical constants (a fresh
    # model's zero biases become one initializer behind Identity nodes)
    alias = {n.output[0]: n.input[0] for n in proto.graph.node if n.op_type == "Identity"}
    w: dict[str, torch.Tensor] = {}
    for node in proto.graph.node:
        if node.op_type != "Conv" or not node.name.endswith("/Conv"):
            continue
        module = node.name.strip("/").removesuffix("/Conv").replace("/", ".")
        for suffix, name in zip(("weight", "bias"), node.input[1:], strict=False):
            for _ in range(len(alias)):
                if name not in alias:
                    break
                name = alias[name]
            if name in init:
                w[f"{module}.{suffix}"] = torch.from_numpy(numpy_helper.to_array(init[name]).copy())

    def get(name: str) -> torch.Tensor:
        if name not in w:
            raise ModelError(f"{path} is not a DRM-Net export: it has no convolution weight {name!r}")
        return w[name].float()

    stem = get("stem.weight")
    model = DRMNet(int(stem.shape[1]) if stem.ndim == 4 else -1)
    _set_block(model.stem, stem, get("stem.bias"))
    for i, enc in enumerate(model.encoder):
        assert isinstance(enc, DWPW)
        _set_block(enc.dw, get(f"encoder.{i}.dw.weight"), get(f"encoder.{i}.dw.bias"))
        _set_block(enc.pw, get(f"encoder.{i}.pw.weight"), get(f"encoder.{i}.pw.bias"))
    for i, dec in enumerate(model.decoder):
        assert isinstance(dec, DWPW)
        p = f"decoder.{i}"
        _set_block(  # depthwise: channels are independent, so the two halves stack
            dec.dw,
            torch.cat([get(f"{p}.dw_up.weight"), get(f"{p}.dw_skip.weight")], 0),
            torch.cat([get(f"{p}.dw_up.bias"), get(f"{p}.dw_skip.bias")], 0),
        )
        _set_block(  # pointwise: pw_up(a) + pw_skip(s) is one 1x1 conv over cat(a, s)
            dec.pw,
            torch.cat([get(f"{p}.pw_up.weight"), get(f"{p}.pw_skip.weight")], 1),
            get(f"{p}.pw_skip.bias"),
        )
    with torch.no_grad():
        model.head.weight.copy_(get("head.weight"))
        assert model.head.bias is not None
        model.head.bias.copy_(get("head.bias"))
    model.eval()
    _check_onnx_mapping(model, path)
    return model


def _check_onnx_mapping(model: DRMNet, path: Path) -> None:
    import onnxruntime as ort

    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    shape = sess.get_inputs()[0].shape
    x = np.random.default_rng(0).random(
        (1, model.in_channels, int(shape[2]), int(shape[3])), dtype=np.float32
    )
    got = sess.run(None, {sess.get_inputs()[0].name: x})[0]
    with torch.no_grad():
        ref = fold_for_inference(model)(torch.from_numpy(x)).numpy()
    diff = float(np.max(np.abs(got - ref)))
    if not diff < 1e-4:
        raise ModelError(f"{path}: the weights mapped back onto DRM-Net differ from the graph by {diff:.1e}")


def load_init(path: Path) -> InitModel:
    """The init model from an ``.onnx`` export (with its ``.json``) or a ``.pt`` checkpoint."""
    if not path.is_file():
        raise ConfigError(f"--init {path} does not exist or is not a file")
    if path.suffix == ".onnx":
        model = drmnet_from_onnx(path)
        meta = read_metadata(path) or ModelMetadata(model_id=path.stem, in_channels=model.in_channels)
        if meta.in_channels != model.in_channels:
            raise ModelError(
                f"{path}: the graph takes {model.in_channels} channels, its JSON says {meta.in_channels}"
            )
        return InitModel(model, meta, "onnx", path)
    if path.suffix == ".pt":
        from glareguard.training.train import load_checkpoint

        try:
            model, ck = load_checkpoint(path)
        except (KeyError, AttributeError, TypeError, RuntimeError, EOFError) as exc:
            raise ConfigError(f"cannot read checkpoint {path}: not a DRM-Net checkpoint ({exc!r})") from exc
        s = ck.get("settings", {})
        hw = s.get("input_hw", (240, 320))
        meta = ModelMetadata(
            model_id=str(s.get("model_id", "drm_net")),
            in_channels=model.in_channels,
            input_height=int(hw[0]),
            input_width=int(hw[1]),
            depth_norm_m=float(s.get("depth_norm_m", 5.0)),
            depth_clip_m=float(s.get("depth_clip_m", 10.0)),
            tau_r=float(min(max(ck.get("val", {}).get("tau_r", 0.3), 0.0), 1.0)),
        )
        return InitModel(model, meta, "checkpoint", path)
    raise ConfigError(f"--init {path}: expected an exported .onnx model or a .pt checkpoint")


def freeze_batch_norm_stats(model: nn.Module) -> None:
    """Training mode with every batch norm in eval mode (running statistics fixed, affine learnt)."""
    model.train()
    for m in model.modules():
        if isinstance(m, nn.BatchNorm2d):
            m.eval()


# --- scoring on the held-out frames ------------------------------------------------------------


def _scores(r: F32, unreliable: npt.NDArray[np.bool_], tau_r: float) -> dict[str, Any]:
    sc = score_reliability(r, unreliable)
    cal = metrics.calibration(np.clip(r, 0.0, 1.0), ~unreliable)
    return {
        "auprc": sc.auprc,
        "f1_at_tau_r": f1_at(1.0 - r.astype(np.float64), unreliable, 1.0 - tau_r),
        "tau_r": tau_r,
        "best_f1": sc.best_f1,
        "best_f1_tau_r": sc.tau_r,
        "ece": cal.ece,
        "base_rate": sc.base_rate,
        "pixels": sc.pixels,
    }


LABEL_DEFINITIONS = {
    "reference": (
        "multi-view reference of the held-out part alone (what a user has): over the pixels it labels "
        "(holes, and valid depth with a reference), unreliable where the target R* < 0.5"
    ),
    "reference_valid": "the same without holes (raw depth 0): is wrong-looking-fine depth found?",
    "true_depth": (
        "the simulator's clean depth (depth_gt/), glareguard.metrics.corrupted_mask at the reference grid: "
        "over pixels with clean depth in [0.17, 10] m, corrupted = hole or |D - D_gt| > max(5 cm, 5 % D_gt)"
    ),
    "true_depth_valid": "the same without holes",
    "scores": (
        "AUPRC and F1 of 1 - R for the unreliable label; F1 at the model's tau_R and at the best threshold "
        "on these frames (an oracle threshold, for comparison only); ECE of R as the probability of the "
        "reliable label, 10 equal-width bins; every pixel of the reference grid"
    ),
}


@dataclass
class _Pixels:
    r: list[F32]
    y: list[npt.NDArray[np.bool_]]

    def add(self, r: F32, y: npt.NDArray[np.bool_], m: npt.NDArray[np.bool_]) -> None:
        self.r.append(r[m])
        self.y.append(y[m])

    def scores(self, tau_r: float) -> dict[str, Any] | None:
        """None when the label kind covers no pixel (no depth_gt/, or no labelled valid depth)."""
        if sum(r.size for r in self.r) == 0:
            return None
        return _scores(np.concatenate(self.r), np.concatenate(self.y), tau_r)


def _label_sets(
    part: CachedSequence, j: int
) -> dict[str, tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_]]]:
    """(unreliable label, pixels) of each label kind for frame ``j`` of a cached part."""
    valid = np.asarray(part.depth[j]) > 0
    labelled = np.asarray(part.weight[j]) > 0
    ref_bad = np.asarray(part.target[j]) < 0.5
    out = {"reference": (ref_bad, labelled), "reference_valid": (ref_bad, labelled & valid)}
    if part.corrupt is not None and part.eval_mask is not None:
        bad = np.asarray(part.corrupt[j]) > 0
        defined = np.asarray(part.eval_mask[j]) > 0
        out["true_depth"] = (bad, defined)
        out["true_depth_valid"] = (bad, defined & valid)
    return out


def score_heldout(
    estimators: dict[str, ReliabilityEstimator],
    recs: list[Any],
    splits: list[TimeSplit],
    parts: list[CachedSequence],
    progress: Any = None,
) -> dict[str, Any]:
    """Scores of each estimator on the held-out frames, per label kind, pooled and per recording."""
    kinds = ("reference", "reference_valid", "true_depth", "true_depth_valid")
    pooled = {e: {k: _Pixels([], []) for k in kinds} for e in estimators}
    per_rec = []
    for rec, split, part in zip(recs, splits, parts, strict=True):
        mine = {e: {k: _Pixels([], []) for k in kinds} for e in estimators}
        h, w = part.depth.shape[1:]
        # the frame before the held-out part (in the gap) is the previous frame at run time
        prev = _clean_depth(rec.frame(split.heldout.start - 1).depth_m)
        for j, i in enumerate(split.heldout):
            fr = rec.frame(i)
            depth = _clean_depth(fr.depth_m)
            labels = _label_sets(part, j)
            for name, est in estimators.items():
                r = np.asarray(resize_nearest(est.predict(fr.rgb, depth, prev), h, w), dtype=np.float32)
                for kind, (y, m) in labels.items():
                    pooled[name][kind].add(r, y, m)
                    mine[name][kind].add(r, y, m)
            prev = depth
            if progress is not None:
                progress(1)
        per_rec.append(
            {
                "recording": str(rec.path),
                "frames": len(split.heldout),
                **{e: {k: mine[e][k].scores(estimators[e].tau_r) for k in kinds} for e in estimators},
            }
        )
    return {
        "frames": sum(len(s.heldout) for s in splits),
        **{e: {k: pooled[e][k].scores(estimators[e].tau_r) for k in kinds} for e in estimators},
        "recordings": per_rec,
    }


# --- the run -----------------------------------------------------------------------------------


@dataclass
class FinetuneResult:
    """Where the run left its files and the report it wrote."""

    model_path: Path
    checkpoint: Path
    report: dict[str, Any]


def _advance(progress: Progress, task: Any) -> Callable[[int], None]:
    def tick(n: int) -> None:
        progress.advance(task, n)

    return tick


def _progress(console: Any) -> Progress:
    return Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[info]}"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=console,
        transient=False,
    )


def _write_heldout_metrics(onnx_path: Path, heldout: dict[str, Any]) -> None:
    """The held-out figures into the fine-tuned model's JSON ``metrics`` (as the card does for the
    shipped model), so the file says what it was measured to do."""
    meta = read_metadata(onnx_path)
    if meta is None:
        return
    m: dict[str, Any] = {"heldout_frames": heldout["frames"]}
    for when in ("before", "after"):
        for kind, sc in heldout[when].items():
            if sc is not None:
                m[f"heldout_{kind}_auprc_{when}"] = sc["auprc"]
                m[f"heldout_{kind}_f1_at_tau_r_{when}"] = sc["f1_at_tau_r"]
    write_metadata(onnx_path, meta.model_copy(update={"metrics": {**meta.metrics, **m}}))


def finetune(settings: FinetuneSettings, command: str = "", console: Any = None) -> FinetuneResult:
    """Fine-tune as configured; writes ``drm_net.onnx`` (+ ``.json``), ``finetuned.pt``, ``history.json``
    and ``finetune.json`` (the before / after report) to ``out_dir``."""
    from glareguard.training.export import export_model

    t0 = time.perf_counter()
    torch.set_num_threads(settings.threads)
    seed_everything(settings.seed)
    if settings.crop_hw is not None and (settings.crop_hw[0] % 16 or settings.crop_hw[1] % 16):
        raise ConfigError(f"crop_hw {settings.crop_hw} must be multiples of 16")
    # every recording is opened (and its split checked) before any long work
    plan = plan_finetune(settings)
    recs, splits, gap = plan.recordings, plan.splits, plan.gap
    init = load_init(settings.init)
    meta = init.meta
    h, w = meta.input_height, meta.input_width
    if settings.crop_hw is not None and (settings.crop_hw[0] > h or settings.crop_hw[1] > w):
        raise ConfigError(f"crop_hw {settings.crop_hw} is larger than the model's input {h}x{w}")
    out = settings.out_dir
    out.mkdir(parents=True, exist_ok=True)
    cache_root = out / ".cache"
    device = pick_device(settings.device)
    seconds: dict[str, float] = {}
    with _progress(console) as progress:
        t = time.perf_counter()
        train_parts: list[CachedSequence] = []
        held_parts: list[CachedSequence] = []
        for n, (rec, split) in enumerate(zip(recs, splits, strict=True)):
            for role, part_frames, into in (
                ("train", split.train, train_parts),
                ("heldout", split.heldout, held_parts),
            ):
                # rebuilt every run: the split, the settings or the recording may have changed
                name = f"{n:02d}-{rec.path.name}-{role}"
                task = progress.add_task(f"reference {rec.path.name} {role}", total=len(part_frames), info="")
                seq = load_part(rec, part_frames, name, h, w)
                build_cache(
                    seq,
                    cache_root,
                    height=h,
                    width=w,
                    reference="multiview",
                    target=settings.target,
                    multiview=settings.multiview,
                    progress=_advance(progress, task),
                )
                into.append(open_cache(cache_root / name))
        seconds["reference"] = round(time.perf_counter() - t, 1)

        before_path = init.path
        if init.kind == "checkpoint":
            # scored through the same runtime path as the result
            before_path = out / "init.onnx"
            export_model(
                init.model,
                before_path,
                tau_r=meta.tau_r,
                model_id=meta.model_id,
                depth_norm_m=meta.depth_norm_m,
                depth_clip_m=meta.depth_clip_m,
                input_hw=(h, w),
            )

        t = time.perf_counter()
        model = init.model.to(device)
        train_frames = [(s, i) for s, part in enumerate(train_parts) for i in range(len(part))]
        opt = torch.optim.Adam(
            model.parameters(), lr=settings.lr, betas=settings.betas, weight_decay=settings.weight_decay
        )
        total = settings.epochs * settings.steps_per_epoch
        sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=total, eta_min=settings.lr_min)
        rng = np.random.default_rng(settings.seed)
        history = []
        task = progress.add_task("fine-tune", total=total, info="")
        for epoch in range(settings.epochs):
            freeze_batch_norm_stats(model)
            running = 0.0
            for step in range(settings.steps_per_epoch):
                b = sample_batch(train_parts, train_frames, settings, meta, rng)
                loss = masked_l1(model(b.x.to(device)), b.target.to(device), b.weight.to(device))
                opt.zero_grad(set_to_none=True)
                loss.backward()  # type: ignore[no-untyped-call]
                opt.step()
                sched.step()
                running += float(loss.detach())
                progress.update(task, advance=1, info=f"epoch {epoch + 1} loss {running / (step + 1):.4f}")
            history.append({"epoch": epoch + 1, "train_loss": running / settings.steps_per_epoch})
        model.eval()
        seconds["train"] = round(time.perf_counter() - t, 1)

        # tau_R from the training part's reference labels (the held-out frames choose nothing)
        tau_frames = validation_frames(train_parts, settings.max_tau_frames)
        preds = predict_frames(model, train_parts, tau_frames, meta, device)
        model.eval()
        rs = [
            p[np.asarray(train_parts[s].weight[i]) > 0] for (s, i), p in zip(tau_frames, preds, strict=True)
        ]
        ys = [
            np.asarray(train_parts[s].target[i])[np.asarray(train_parts[s].weight[i]) > 0] < 0.5
            for s, i in tau_frames
        ]
        tau = score_reliability(np.concatenate(rs), np.concatenate(ys))
        tau_r = float(min(max(tau.tau_r, 0.0), 1.0)) if np.isfinite(tau.tau_r) else meta.tau_r

        model = model.cpu()
        ckpt = out / "finetuned.pt"
        model_id = settings.model_id or f"{meta.model_id}-ft"
        torch.save(
            {
                "model": model.state_dict(),
                "settings": {
                    "in_channels": model.in_channels,
                    "input_hw": [h, w],
                    "model_id": model_id,
                    "depth_norm_m": meta.depth_norm_m,
                    "depth_clip_m": meta.depth_clip_m,
                },
                "val": {"tau_r": tau_r},
                "epoch": settings.epochs,
                "history": history,
                "finetune": settings.model_dump(mode="json"),
            },
            ckpt,
        )
        onnx_path = out / "drm_net.onnx"
        parity = export_model(
            model,
            onnx_path,
            tau_r=tau_r,
            model_id=model_id,
            depth_norm_m=meta.depth_norm_m,
            depth_clip_m=meta.depth_clip_m,
            input_hw=(h, w),
            extra={
                "finetune": {
                    "init": str(init.path),
                    "recordings": [str(p) for p in settings.recordings],
                    "splits": [s.to_dict() for s in splits],
                    "epochs": settings.epochs,
                    "steps_per_epoch": settings.steps_per_epoch,
                    "batch_size": settings.batch_size,
                    "crop_hw": settings.crop_hw,
                    "seed": settings.seed,
                    "seconds_train": seconds["train"],
                    "tau_r_chosen_on": "training part, reference labels",
                },
                "sigma": settings.multiview.sigma.model_dump(),
            },
        )

        t = time.perf_counter()
        ests = {
            "before": ReliabilityEstimator(before_path, threads=settings.threads),
            "after": ReliabilityEstimator(onnx_path, threads=settings.threads),
        }
        for est in ests.values():
            est.setup()
        n_held = sum(len(s.heldout) for s in splits)
        task = progress.add_task("held-out before/after", total=n_held, info="")
        heldout = score_heldout(ests, recs, splits, held_parts, lambda k: progress.advance(task, k))
        seconds["eval"] = round(time.perf_counter() - t, 1)
    _write_heldout_metrics(onnx_path, heldout)
    seconds["total"] = round(time.perf_counter() - t0, 1)
    report = {
        "command": command,
        "init": {
            "path": str(init.path),
            "kind": init.kind,
            "sha256": file_sha256(init.path),
            "model_id": meta.model_id,
            "tau_r": meta.tau_r,
        },
        "model": {
            "path": str(onnx_path),
            "sha256": file_sha256(onnx_path),
            "model_id": model_id,
            "tau_r": tau_r,
            "tau_r_chosen_on": "training part, reference labels (best F1)",
            "parity_max_abs_diff": parity,
            "checkpoint": str(ckpt),
        },
        "recordings": [
            {
                "path": str(rec.path),
                "frames": len(rec),
                "has_depth_gt": bool(rec.has_depth_gt),
                "info": rec.info,
                **split.to_dict(),
            }
            for rec, split in zip(recs, splits, strict=True)
        ],
        "train_frames": len(train_frames),
        "heldout_frames": n_held,
        "gap_frames": gap,
        "settings": settings.model_dump(mode="json"),
        "history": history,
        "seconds": seconds,
        "heldout": heldout,
        "definitions": LABEL_DEFINITIONS,
    }
    text = json.dumps(report, indent=2, default=str) + "\n"
    (out / "finetune.json").write_text(text, encoding="utf-8")
    (out / "history.json").write_text(json.dumps(history, indent=2) + "\n", encoding="utf-8")
    return FinetuneResult(onnx_path, ckpt, report)
