"""DRM-Net commands: train, export, model info/eval, reliability scoring, reference stress test, bench.

Heavy modules (torch, onnxruntime, the training code) are imported inside the commands.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.table import Table

from glareguard.cli.app import check_out_dir, check_out_file, check_positive, write_out_text

model_app = typer.Typer(help="The shipped DRM-Net model file: info and evaluation.", no_args_is_help=True)
console = Console()


RealDataset = Annotated[
    Path,
    typer.Argument(help="real frames laid out like cleargrasp-d435: depth.txt, rgb.txt, depth/, depth_ref/"),
]


def _write_json(path: Path | None, data: Any) -> None:
    if path is not None:
        write_out_text(path, json.dumps(data, indent=2, default=str) + "\n")
        console.print(f"wrote {path}")


def _load_checkpoint(path: Path) -> tuple[Any, dict[str, Any]]:
    """``load_checkpoint``, with a file that is not a DRM-Net checkpoint refused by name."""
    import pickle

    from glareguard.errors import ConfigError
    from glareguard.training.train import load_checkpoint

    try:
        return load_checkpoint(path)
    except (pickle.UnpicklingError, EOFError, KeyError, AttributeError, TypeError, RuntimeError) as exc:
        raise ConfigError(f"cannot read checkpoint {path}: not a DRM-Net checkpoint ({exc!r})") from exc


def _parse_crop(text: str | None) -> tuple[int, int] | None:
    from glareguard.errors import ConfigError

    if not text:
        return None
    try:
        h, w = (int(v) for v in text.lower().split("x"))
    except ValueError as exc:
        raise ConfigError(f"expected HxW such as 128x160 (height x width), got {text!r}") from exc
    return (h, w)


def train_cmd(
    inputs: Annotated[
        list[Path],
        typer.Argument(
            help="corpus folder with TUM recordings and splits.json; with --init, the posed recordings",
            metavar="CORPUS | RECORDING...",
        ),
    ],
    out: Annotated[
        Path | None,
        typer.Option(help="run folder: checkpoints, history, exported model (runs/drm_net; runs/finetune)"),
    ] = None,
    config: Annotated[
        Path | None, typer.Option(help="YAML file of TrainSettings (FinetuneSettings with --init)")
    ] = None,
    set_: Annotated[list[str] | None, typer.Option("--set", help="override, e.g. --set epochs=10")] = None,
    epochs: Annotated[int | None, typer.Option(help="epochs (paper: 60; fine-tune: 4)")] = None,
    steps_per_epoch: Annotated[
        int | None, typer.Option(help="batches per epoch (one pass; fine-tune: 50)")
    ] = None,
    crop: Annotated[
        str | None, typer.Option(help="random training crops HxW, multiples of 16 (fine-tune: 128x160)")
    ] = None,
    channels: Annotated[int | None, typer.Option(help="5 (RGB-D + delta depth) or 4 (RGB-D only)")] = None,
    target: Annotated[str | None, typer.Option(help="soft | binary")] = None,
    reference: Annotated[
        str | None, typer.Option(help="multiview | temporal | truth (simulated corpora: clean depth as D*)")
    ] = None,
    seed: Annotated[int | None, typer.Option()] = None,
    threads: Annotated[int | None, typer.Option(help="torch CPU threads")] = None,
    resume: Annotated[bool, typer.Option(help="continue from OUT/last.pt")] = False,
    export: Annotated[Path | None, typer.Option(help="ONNX path (default OUT/drm_net.onnx)")] = None,
    init: Annotated[
        Path | None,
        typer.Option(help="fine-tune this model (.onnx export or .pt checkpoint) on the RECORDINGs"),
    ] = None,
    heldout: Annotated[
        float | None, typer.Option(help="with --init: share of each recording held out at its end (0.25)")
    ] = None,
    gap: Annotated[
        int | None, typer.Option(help="with --init: frames left out before the held-out part (16)")
    ] = None,
    report: Annotated[
        Path | None, typer.Option(help="with --init: also write the before/after report here")
    ] = None,
) -> None:
    """Train DRM-Net (self-supervised, multi-view reference) and export the best checkpoint to ONNX.

    With --init MODEL, fine-tune MODEL on your own posed recordings instead: each is split by time
    (the last --heldout share held out, --gap frames between), the model trains on the first part and
    OUT/finetune.json reports AUPRC / F1 / ECE before and after on the held-out frames."""
    from glareguard.errors import ConfigError

    if init is not None:
        why = {
            "--channels": "the channels are the init model's",
            "--reference": "a fine-tune uses the multi-view reference",
            "--export": "the model goes to OUT/drm_net.onnx",
            "--resume": "a fine-tune takes minutes: run it again",
        }
        refused: tuple[tuple[str, object], ...] = (
            ("--channels", channels),
            ("--reference", reference),
            ("--export", export),
            ("--resume", True if resume else None),
        )
        for flag, given in refused:
            if given is not None:
                raise ConfigError(f"{flag} does not apply to a fine-tune (--init): {why[flag]}")
        overrides = list(set_ or [])
        knobs: tuple[tuple[str, object], ...] = (
            ("epochs", epochs),
            ("steps_per_epoch", steps_per_epoch),
            ("target", target),
            ("seed", seed),
            ("threads", threads),
            ("heldout_fraction", heldout),
            ("gap_frames", gap),
        )
        for key, val in knobs:
            if val is not None:
                overrides.append(f"{key}={val}")
        _finetune(inputs, out or Path("runs/finetune"), init, config, overrides, _parse_crop(crop), report)
        return

    finetune_only: tuple[tuple[str, object], ...] = (
        ("--heldout", heldout),
        ("--gap", gap),
        ("--report", report),
    )
    for flag, given in finetune_only:
        if given is not None:
            raise ConfigError(f"{flag} applies to a fine-tune only (give --init MODEL)")
    if len(inputs) != 1:
        raise ConfigError(
            f"train takes one corpus folder, got {len(inputs)} paths (fine-tune recordings with --init MODEL)"
        )
    corpus = inputs[0]
    out = out or Path("runs/drm_net")
    check_out_dir(out)  # before torch is imported and the corpus cached
    check_out_file(export, "--export")
    from glareguard.settings import load_settings
    from glareguard.training.export import export_model
    from glareguard.training.train import TrainSettings, train

    overrides = [f"corpus={corpus}", f"out_dir={out}", *(set_ or [])]
    for key, val in (
        ("epochs", epochs),
        ("steps_per_epoch", steps_per_epoch),
        ("in_channels", channels),
        ("target", target),
        ("reference", reference),
        ("seed", seed),
        ("threads", threads),
    ):
        if val is not None:
            overrides.append(f"{key}={val}")
    crop_hw = _parse_crop(crop)
    if crop_hw is not None:
        overrides.append(f"crop_hw=[{crop_hw[0]}, {crop_hw[1]}]")
    settings = load_settings(TrainSettings, config, overrides)
    result = train(settings, resume=resume, console=console)
    model, ck = _load_checkpoint(result.best_checkpoint)
    onnx_path = export or settings.out_dir / "drm_net.onnx"
    metrics: dict[str, object] = {
        "val_auprc": result.val.auprc,
        "val_best_f1": result.val.best_f1,
        "val_label": result.val_label,
        "val_base_rate": result.val.base_rate,
    }
    extra: dict[str, object] = {
        "training": {
            "corpus": str(settings.corpus),
            "epochs": settings.epochs,
            "best_epoch": ck["epoch"],  # the checkpoint exported: best validation AUPRC
            "steps_per_epoch": settings.steps_per_epoch,
            "batch_size": settings.batch_size,
            "crop_hw": settings.crop_hw,
            "train_frames": result.train_frames,
            "val_frames": result.val_frames,
            "reference": settings.reference,
            "truth_scenes": list(settings.truth_scenes),
            "target": settings.target,
            "seed": settings.seed,
            "seconds": round(result.seconds, 1),
        },
        "sigma": settings.multiview.sigma.model_dump(),
    }
    parity = export_model(
        model,
        onnx_path,
        tau_r=result.val.tau_r,
        metrics=metrics,
        extra=extra,
        model_id=settings.model_id,
        depth_norm_m=settings.depth_norm_m,
        depth_clip_m=settings.depth_clip_m,
        input_hw=settings.input_hw,
    )
    console.print(
        f"best epoch {ck['epoch']}: val AUPRC {result.val.auprc:.3f}, best F1 {result.val.best_f1:.3f}, "
        f"tau_R {result.val.tau_r:.3f}; exported {onnx_path} (parity {parity:.1e}) in {result.seconds:.0f} s"
    )


def _finetune(
    recordings: list[Path],
    out: Path,
    init: Path,
    config: Path | None,
    overrides: list[str],
    crop_hw: tuple[int, int] | None,
    report: Path | None,
) -> None:
    """``glareguard train --init``: every input is checked before torch is imported."""
    import shlex
    import sys

    check_out_dir(out)
    check_out_file(report, "--report")
    from glareguard.errors import ConfigError

    if not init.is_file():
        raise ConfigError(f"--init {init} does not exist or is not a file")
    from glareguard.settings import load_settings
    from glareguard.training.finetune_plan import FinetuneSettings, plan_finetune

    # JSON is YAML: the quoted list reaches the settings as the exact path strings
    items = [f"init={init}", f"out_dir={out}", f"recordings={json.dumps([str(r) for r in recordings])}"]
    items += overrides
    if crop_hw is not None:
        items.append(f"crop_hw=[{crop_hw[0]}, {crop_hw[1]}]")
    settings = load_settings(FinetuneSettings, config, items, label="fine-tune")
    plan_finetune(settings)  # recordings, poses and splits, before torch is imported
    from glareguard.training.finetune import finetune

    command = shlex.join(["glareguard", *sys.argv[1:]]) if sys.argv[1:2] == ["train"] else ""
    res = finetune(settings, command=command, console=console)
    rep = res.report
    if report is not None:
        _write_json(report, rep)
    table = Table(title=f"held-out frames ({rep['heldout_frames']}): before -> after")
    for col in ("labels", "AUPRC", "F1 @ tau_R", "best F1", "ECE", "base rate"):
        table.add_column(col, justify="right")
    for kind in ("reference", "reference_valid", "true_depth", "true_depth_valid"):
        b, a = rep["heldout"]["before"][kind], rep["heldout"]["after"][kind]
        if b is None or a is None:
            continue
        table.add_row(
            kind,
            *(f"{b[k]:.3f} -> {a[k]:.3f}" for k in ("auprc", "f1_at_tau_r", "best_f1", "ece")),
            f"{a['base_rate']:.3f}",
        )
    console.print(table)
    console.print(
        f"fine-tuned on {rep['train_frames']} frames in {rep['seconds']['train']:.0f} s "
        f"(total {rep['seconds']['total']:.0f} s); tau_R {rep['model']['tau_r']:.3f}; "
        f"wrote {res.model_path}, {res.checkpoint} and {settings.out_dir / 'finetune.json'}"
    )


def export_cmd(
    checkpoint: Annotated[Path, typer.Argument(help="a .pt checkpoint written by glareguard train")],
    out: Annotated[Path, typer.Option(help="ONNX file to write (metadata goes beside it)")],
    tau_r: Annotated[float | None, typer.Option(help="override the validation-chosen tau_R")] = None,
) -> None:
    """Export a checkpoint to ONNX (concat-free, batch norm folded) and check parity with PyTorch."""
    check_out_file(out)
    from glareguard.training.export import export_model

    model, ck = _load_checkpoint(checkpoint)
    val = ck.get("val", {})
    tau = tau_r if tau_r is not None else float(val.get("tau_r", 0.3))
    hw = ck.get("settings", {}).get("input_hw", (240, 320))
    parity = export_model(
        model,
        out,
        tau_r=tau,
        metrics={f"val_{k}": v for k, v in val.items()},
        input_hw=(int(hw[0]), int(hw[1])),
    )
    console.print(f"exported {out}: max |ORT - PyTorch| = {parity:.2e}, tau_R {tau:.3f}")


@model_app.command("info")
def info_cmd(
    model: Annotated[Path | None, typer.Option(help="ONNX file (default: the shipped model)")] = None,
) -> None:
    """Print {"path", "parameters", "gflops", "tau_r", "metrics"} of a model as JSON (loads it first)."""
    from glareguard.services.reliability.estimator import ReliabilityEstimator

    est = ReliabilityEstimator(model, threads=1)
    est.setup()
    meta = est.metadata
    from glareguard.training.arch import count_gflops, count_weights

    info = {
        "path": str(est.model_path),
        "model_id": meta.model_id,
        "parameters": meta.weights if meta.weights is not None else count_weights(meta.in_channels),
        "parameters_with_bias_and_bn": meta.parameters,
        "gflops": meta.gflops
        if meta.gflops is not None
        else round(count_gflops(meta.in_channels, meta.input_height, meta.input_width), 4),
        "tau_r": meta.tau_r,
        "input": [1, meta.in_channels, meta.input_height, meta.input_width],
        "providers": est.providers,
        "metrics": meta.metrics,
    }
    typer.echo(json.dumps(info, indent=2))


@model_app.command("eval")
def eval_cmd(
    corpus: Annotated[Path, typer.Argument(help="corpus with splits.json (simulated, with depth_gt/)")],
    split: Annotated[str, typer.Option(help="split to score")] = "test",
    model: Annotated[Path | None, typer.Option(help="ONNX file (default: the shipped model)")] = None,
    out: Annotated[Path | None, typer.Option(help="JSON result file")] = None,
) -> None:
    """AUPRC and F1 of 1 - R for corrupted pixels on held-out simulated sequences."""
    check_out_file(out)
    from rich.progress import Progress

    from glareguard.errors import InputError, RecordingError
    from glareguard.services.reliability.estimator import ReliabilityEstimator
    from glareguard.training.cache import read_splits
    from glareguard.training.evaluate import evaluate_sequences

    splits = read_splits(corpus)
    if split not in splits:
        raise InputError(f"--split must be one of {', '.join(splits)}, got {split!r}")
    names = splits[split]
    if not names:
        raise RecordingError(f"{corpus / 'splits.json'}: split {split!r} lists no sequences")
    paths = [corpus / n for n in names]
    est = ReliabilityEstimator(model)
    with Progress(console=console) as progress:
        task = progress.add_task(f"scoring {split}", total=None)
        res = evaluate_sequences(est, paths, progress=lambda n: progress.advance(task, n))
    table = Table(title=f"DRM-Net on {split} ({len(paths)} sequences)")
    for col in ("AUPRC", "F1 @ tau_R", "tau_R", "best F1", "base rate"):
        table.add_column(col)
    table.add_row(*(f"{res[k]:.3f}" for k in ("auprc", "f1_at_tau_r", "tau_r", "best_f1", "base_rate")))
    console.print(table)
    console.print(res["definition"])
    _write_json(out, res)


@model_app.command("resize")
def resize_cmd(
    model: Annotated[
        Path, typer.Argument(help="ONNX file with its .json (e.g. glareguard/models/drm_net.onnx)")
    ],
    out: Annotated[Path, typer.Option(help="ONNX file to write (metadata goes beside it)")],
    input_hw: Annotated[
        str, typer.Option("--input", help="network input HxW, multiples of 16, e.g. 128x224")
    ],
    model_id: Annotated[
        str | None, typer.Option(help="model_id of the new file (default: MODEL's + _HxW)")
    ] = None,
    tau_from: Annotated[
        Path | None,
        typer.Option(
            help="corpus with splits.json: re-pick tau_R as the best F1 on its navigation val sequences, as training does"
        ),
    ] = None,
) -> None:
    """MODEL's weights at another input resolution (cheaper inference on a coarser input); then measure
    it with `glareguard model card --model OUT --update-model`."""
    check_out_file(out)
    from glareguard.training.resize_model import resize_model

    hw = _parse_crop(input_hw)
    if hw is None:
        raise typer.BadParameter("--input HxW is required")
    path = resize_model(model, out, hw[0], hw[1], model_id)
    console.print(f"wrote {path} ({hw[0]}x{hw[1]})")
    if tau_from is not None:
        from glareguard.services.reliability.estimator import ReliabilityEstimator
        from glareguard.services.reliability.model_file import read_metadata, write_metadata
        from glareguard.training.cache import read_splits
        from glareguard.training.card import split_corpus_by_scene
        from glareguard.training.evaluate import evaluate_sequences

        val = read_splits(tau_from).get("val") or []
        # as training picks it: on the navigation sequences (the frames fusion applies tau_R to)
        names = split_corpus_by_scene(tau_from, val)[0] or val
        res = evaluate_sequences(ReliabilityEstimator(path), [tau_from / n for n in names])
        meta = read_metadata(path)
        assert meta is not None
        meta.tau_r = float(res["best_f1_tau_r"])
        write_metadata(path, meta)
        console.print(f"tau_R {meta.tau_r:.3f} (best F1 {res['best_f1']:.3f} on {len(names)} val sequences)")


@model_app.command("card")
def card_cmd(
    corpus: Annotated[
        Path, typer.Argument(help="simulated corpus with splits.json (made with --make-corpus)")
    ],
    real: Annotated[
        Path | None,
        typer.Option(help="real frames with depth_ref/ (e.g. ../shared/data/real/cleargrasp-d435)"),
    ] = None,
    model: Annotated[Path | None, typer.Option(help="ONNX file (default: the shipped model)")] = None,
    out: Annotated[Path, typer.Option(help="JSON of every figure and its timings")] = Path(
        "docs/model/card.json"
    ),
    make_corpus: Annotated[
        bool, typer.Option(help="first regenerate CORPUS with the pinned generator (sim_corpus 40 4 4)")
    ] = False,
    update_model: Annotated[
        bool,
        typer.Option(help="also replace `metrics` in the model's JSON (drm_net.json) with these figures"),
    ] = False,
) -> None:
    """The model card's figures, measured: model eval on the val and test splits and eval-real, into
    OUT (and with --update-model into the model's JSON), each with the command that wrote it."""
    import time

    check_out_file(out)
    from glareguard.errors import RecordingError
    from glareguard.services.reliability.estimator import ReliabilityEstimator
    from glareguard.services.reliability.model_file import file_sha256
    from glareguard.training.cache import read_splits
    from glareguard.training.card import (
        CORPUS_COMMAND,
        CORPUS_FRAMES,
        CORPUS_SEEDS,
        CORPUS_TABLETOP,
        card_metrics,
        split_corpus_by_scene,
        write_card_metrics,
    )
    from glareguard.training.evaluate import evaluate_real, evaluate_sequences

    seconds: dict[str, float] = {}
    if make_corpus:
        from glareguard.training.sim_corpus import make_corpus as make

        t0 = time.perf_counter()
        make(corpus, CORPUS_FRAMES, CORPUS_SEEDS, CORPUS_TABLETOP)
        seconds["make_corpus"] = round(time.perf_counter() - t0, 1)
    elif not (corpus / "splits.json").exists():
        raise RecordingError(
            f"{corpus} has no splits.json: make it with --make-corpus ({CORPUS_COMMAND.replace('CORPUS', str(corpus))})"
        )
    splits = read_splits(corpus)
    est = ReliabilityEstimator(model)
    est.setup()
    results: dict[str, Any] = {}
    tabletop: dict[str, Any] = {}
    for split in ("val", "test"):
        if not splits.get(split):
            raise RecordingError(f"{corpus / 'splits.json'}: split {split!r} lists no sequences")
        nav, table = split_corpus_by_scene(corpus, splits[split])
        if not nav:
            raise RecordingError(f"{corpus / 'splits.json'}: split {split!r} lists no navigation sequences")
        t0 = time.perf_counter()
        results[split] = evaluate_sequences(est, [corpus / n for n in nav])
        if table:
            tabletop[split] = evaluate_sequences(est, [corpus / n for n in table])
        seconds[f"eval_{split}"] = round(time.perf_counter() - t0, 1)
        console.print(
            f"{split}: AUPRC {results[split]['auprc']:.3f}, F1 at tau_R {results[split]['f1_at_tau_r']:.3f}"
            + (f"; table-top AUPRC {tabletop[split]['auprc']:.3f}" if table else "")
        )
    real_res = None
    if real is not None:
        t0 = time.perf_counter()
        real_res = evaluate_real(est, real)
        seconds["eval_real"] = round(time.perf_counter() - t0, 1)
        console.print(f"real: AUPRC {real_res['overall']['auprc_model']:.3f}")
    command = " ".join(
        ["glareguard model card", str(corpus)]
        + ([f"--real {real}"] if real is not None else [])
        + ([f"--model {model}"] if model is not None else [])
        + ([f"--out {out}"])
    )
    metrics = card_metrics(results["val"], results["test"], real_res, command, tabletop or None)
    card = {
        "model": str(est.model_path.name),
        "model_sha256": file_sha256(est.model_path),
        "tau_r": est.tau_r,
        "corpus": {
            "path": str(corpus),
            "regenerate": CORPUS_COMMAND.replace("CORPUS", str(corpus)),
            "splits": splits,
        },
        "command": command,
        "seconds": seconds,
        "metrics": metrics,
        "val": results["val"],
        "test": results["test"],
        "tabletop": tabletop or None,
        "real": None if real_res is None else {k: real_res[k] for k in ("dataset", "overall", "definitions")},
    }
    _write_json(out, card)
    if update_model:
        console.print(f"wrote metrics to {write_card_metrics(est.model_path, metrics)}")


@model_app.command("eval-real")
def eval_real_cmd(
    dataset: RealDataset,
    model: Annotated[Path | None, typer.Option(help="ONNX file (default: the shipped model)")] = None,
    out: Annotated[
        Path | None, typer.Option(help="folder for eval_real.json and the pictures (one per frame)")
    ] = None,
) -> None:
    """Check a camera: AUPRC of 1 - R for wrong-while-valid pixels (> 2 cm off), the 5x5 heuristic's
    AUPRC on the same pixels, ECE of R and missing / correct / wrong counts, per frame and overall."""
    if out is not None:
        from glareguard.extras import require

        check_out_dir(out)
        require("plots", what="eval-real --out (its pictures)")  # before any frame is scored
    from glareguard.services.reliability.estimator import ReliabilityEstimator
    from glareguard.training.evaluate import evaluate_real

    res = evaluate_real(ReliabilityEstimator(model), dataset, figures=out)

    def f(v: float | None) -> str:
        return "-" if v is None else f"{v:.3f}"

    rows = [*res["frames"], {"frame": "all", **res["overall"]}]
    scores = Table(title=f"real frames {dataset} (model {res['model_id']}): wrong = > 2 cm off")
    for col in ("frame", "valid px", "base rate", "AUPRC 1-R", "AUPRC heur.", "ECE R", "ECE heur."):
        scores.add_column(col, justify="right")
    counts = Table(title="pixels with reference: counts at max(1 cm, 2 % D_ref); mean R")
    for col in ("frame", "missing", "correct", "wrong", "R holes", "R > 2 cm", "R <= 2 cm"):
        counts.add_column(col, justify="right")
    for row in rows:
        c, m = row["counts"], row["mean_r"]
        scores.add_row(
            row["frame"],
            f"{row['pixels_valid']:,}",
            *(
                f(row[k])
                for k in ("base_rate", "auprc_model", "auprc_heuristic", "ece_model", "ece_heuristic")
            ),
        )
        counts.add_row(
            row["frame"],
            *(f"{c[k]:,}" for k in ("missing", "correct", "wrong")),
            *(f(m[k]) for k in ("hole", "wrong_while_valid", "within_tolerance")),
        )
    console.print(scores)
    console.print(counts)
    for key, text in res["definitions"].items():
        console.print(f"{key}: {text}", highlight=False)
    if out is not None:
        _write_json(out / "eval_real.json", res)


@model_app.command("cues")
def cues_cmd(
    dataset: RealDataset,
    model: Annotated[Path | None, typer.Option(help="ONNX file (default: the shipped model)")] = None,
    out: Annotated[Path | None, typer.Option(help="JSON file for the per-frame and pooled AUPRC")] = None,
) -> None:
    """Would a local cue help R? AUPRC of each cue (hole density, depth std, colour saturation...) for
    the wrong-while-valid pixels (> 2 cm off), next to 1 - R and the 5x5 heuristic, per frame and pooled."""
    if out is not None:
        check_out_file(out)
    from glareguard.services.reliability.estimator import ReliabilityEstimator
    from glareguard.training.evaluate import evaluate_cues

    res = evaluate_cues(ReliabilityEstimator(model), dataset)
    rows = [*res["frames"], {"frame": "all", **res["overall"]}]
    names = list(res["overall"]["auprc"])
    table = Table(title=f"AUPRC for wrong-while-valid pixels, {dataset} (model {res['model_id']})")
    table.add_column("cue", no_wrap=True)
    for row in rows:
        table.add_column(row["frame"], justify="right")
    table.add_row(
        "base rate", *(f"{r['base_rate']:.4f}" if r["base_rate"] is not None else "-" for r in rows)
    )
    for name in names:
        vals = [r["auprc"].get(name) for r in rows]
        table.add_row(name, *("-" if v is None else f"{v:.3f}" for v in vals))
    console.print(table)
    for key, text in res["definitions"].items():
        console.print(f"{key}: {text}", highlight=False)
    if out is not None:
        _write_json(out, res)


def reliability_cmd(
    dataset: Annotated[Path, typer.Argument(help="TUM-layout recording (depth.txt, depth/, rgb.txt, rgb/)")],
    out: Annotated[Path, typer.Option(help="folder for the 16-bit reliability PNGs")],
    model: Annotated[Path | None, typer.Option(help="ONNX file (default: the shipped model)")] = None,
    threads: Annotated[int, typer.Option(help="ONNX Runtime threads")] = 2,
) -> None:
    """Score every depth frame: OUT/<name>.png = round(R x 65535), uint16, at the depth resolution."""
    from rich.progress import Progress

    from glareguard.services.reliability.estimator import ReliabilityEstimator
    from glareguard.services.reliability.score_dataset import score_dataset

    check_out_dir(out)
    est = ReliabilityEstimator(model, threads=threads)
    with Progress(console=console) as progress:
        task = progress.add_task("reliability", total=None)

        def tick(done: int, total: int) -> None:
            progress.update(task, completed=done, total=total)

        rep = score_dataset(dataset, out, est, progress=tick)
    console.print(
        f"wrote {len(rep.written)} reliability maps to {out} (model {est.model_id}, tau_R {est.tau_r:.2f}): "
        f"mean R {rep.mean_reliability:.3f}, share below tau_R {rep.low_ratio:.3f}"
    )
    for note in rep.notes:
        console.print(f"[yellow]note:[/] {note}")


def stress_cmd(
    artifacts: Annotated[int, typer.Option(help="artifacts per length")] = 20,
    stride: Annotated[int, typer.Option(help="multi-view buffer stride in frames")] = 4,
    speed: Annotated[float, typer.Option(help="robot speed m/s (30 FPS)")] = 0.5,
    seed: Annotated[int, typer.Option()] = 0,
    out: Annotated[Path | None, typer.Option(help="JSON result file")] = None,
) -> None:
    """Persistent-artifact survival: 5-frame temporal filter vs multi-view reference (paper III.C)."""
    from glareguard.errors import InputError

    check_positive(artifacts=artifacts, stride=stride, speed=speed)
    if seed < 0:
        raise InputError(f"--seed must be >= 0, got {seed}")
    check_out_file(out)
    from glareguard.reference.stress import run_stress

    results = run_stress(artifacts_per_length=artifacts, seed=seed, speed_mps=speed, stride=stride)
    table = Table(title="artifact survival in the reference depth (share of artifact pixel-frames)")
    for col in ("artifact frames", "pixel-frames", "temporal filter (5-frame median)", "multi-view"):
        table.add_column(col)
    for r in results:
        table.add_row(
            str(r.length),
            str(r.pixel_frames),
            f"{100 * r.temporal_survival:.1f} %",
            f"{100 * r.multiview_survival:.2f} %",
        )
    console.print(table)
    console.print(
        "paper: 45 % of 3-frame artifacts survive a 5-frame temporal filter; multi-view < 1.2 % at 5 frames"
    )
    _write_json(
        out,
        {
            "settings": {
                "artifacts_per_length": artifacts,
                "stride": stride,
                "speed_mps": speed,
                "seed": seed,
            },
            "results": [r.__dict__ for r in results],
        },
    )


def bench_reliability_cmd(
    out: Annotated[Path, typer.Option(help="JSON result file")],
    model: Annotated[Path | None, typer.Option(help="ONNX file (default: the shipped model)")] = None,
    runs: Annotated[int, typer.Option(help="timed runs per configuration")] = 200,
) -> None:
    """DRM-Net latency at 320x240: ONNX Runtime CPU 1/2 threads (+CUDA if present) and PyTorch eager."""
    check_positive(runs=runs)
    check_out_file(out)
    from glareguard.bench.reliability import run_benchmark

    res = run_benchmark(model, runs=runs)
    table = Table(title=f"DRM-Net inference, input {res['input_shape']}")
    for col in ("backend", "provider", "threads", "spin", "median ms", "p99 ms"):
        table.add_column(col)
    for c in res["cases"]:
        spin = str(c.get("spin", "-"))
        table.add_row(
            c["backend"],
            c["provider"],
            str(c["threads"]),
            spin,
            f"{c['median_ms']:.2f}",
            f"{c['p99_ms']:.2f}",
        )
    console.print(table)
    frames = Table(title="one 848x480 frame: preprocess + infer + upsample + quantise")
    for col in ("model", "input", "path", "threads", "median ms", "CPU ms / frame"):
        frames.add_column(col)
    for c in res["frame_cases"]:
        frames.add_row(
            c["model"],
            "x".join(str(v) for v in c["input_hw"]),
            c["path"],
            str(c["threads"]),
            f"{c['median_ms']:.2f}",
            f"{c['cpu_ms_per_frame']:.2f}",
        )
    console.print(frames)
    machine = res["machine"]
    console.print(f"load average (1 min) {machine['load_average_1m']:.2f} on {machine['cpus']} CPUs")
    for s in res["skipped"]:
        console.print(f"skipped: {s}")
    _write_json(out, res)


def register(app: typer.Typer, bench_app: typer.Typer) -> None:
    """Add the DRM-Net commands to the glareguard CLI."""
    app.command("train")(train_cmd)
    app.command("export")(export_cmd)
    app.command("reliability")(reliability_cmd)
    app.command("reference-stress")(stress_cmd)
    app.add_typer(model_app, name="model")
    bench_app.command("reliability")(bench_reliability_cmd)
