"""``glareguard eval``: the closed-loop evaluation (every table of the paper) or recordings' costmap metrics."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.console import Console
from rich.table import Table

from glareguard.cli.app import check_out_dir, check_positive

if TYPE_CHECKING:
    from glareguard.evaluation.profiles import EvalProfile


def eval_cmd(
    out: Annotated[Path, typer.Option("--out", help="Output folder for report.md, results.json and plots.")],
    profile: Annotated[str, typer.Option("--profile", help="quick | full (| tiny for tests).")] = "quick",
    dataset: Annotated[
        list[Path] | None,
        typer.Option(
            "--dataset",
            help="TUM-layout recording with map.yaml (repeatable): costmap metrics; a bag or recording "
            "without map.yaml: DRM-RGF against validity gating without ground truth (phantom and "
            "flickering cells, gated share, degraded time, both maps as a picture).",
        ),
    ] = None,
    model: Annotated[
        Path | None, typer.Option("--model", help="DRM-Net ONNX file (default: the shipped model).")
    ] = None,
    workers: Annotated[
        int | None, typer.Option("--workers", help="Worker processes (default: the profile's).")
    ] = None,
    ablation_dir: Annotated[
        Path | None,
        typer.Option(
            "--ablation-dir", help="Folder with Table IV's ablation models (default: the model's folder)."
        ),
    ] = None,
    deadline: Annotated[
        str | None,
        typer.Option(
            "--deadline", help="UTC HH:MM after which no new trial starts; the report shows the N reached."
        ),
    ] = None,
    cameras: Annotated[
        int | None,
        typer.Option(
            "--cameras",
            help="Cameras of the standard rig on the robot, all fused into one costmap: 1 = front "
            "(default: the profile's, 1), 3 = front + left + right, 4 = + rear. The TSDF baseline "
            "fuses one camera only (its trials fail with more).",
        ),
    ] = None,
    compare_cameras: Annotated[
        str | None,
        typer.Option(
            "--compare-cameras",
            help="Instead of the tables: the same L2 tasks with each rig size, e.g. 1,3; writes "
            "OUT/multicam.json.",
        ),
    ] = None,
    methods: Annotated[
        str | None,
        typer.Option(
            "--methods",
            help="--compare-cameras: comma-separated methods (default drm_rgf:rate,spatial_median: "
            "DRM+RGF as deploy/fusion.yaml ships it and the median baseline).",
        ),
    ] = None,
    trials: Annotated[
        int | None,
        typer.Option(
            "--trials", help="--compare-cameras: trials per setting (default: the profile's Table V N)."
        ),
    ] = None,
) -> None:
    """Re-run the paper's Tables III-X in closed loop on the simulator, or score recordings (--dataset)."""
    from glareguard.evaluation.profiles import get_profile

    check_out_dir(out)
    if workers is not None:
        check_positive(workers=workers)
    console = Console()
    command = "glareguard " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    if dataset and not any((Path(p) / "map.yaml").is_file() for p in dataset):
        # no reference map: what the user's own bag or recording says without ground truth
        from glareguard.evaluation.summary import FLICKER_CHANGES, run_summary

        if any(not (Path(p) / "depth.txt").is_file() for p in dataset):
            from glareguard.extras import require

            require("ros", "rosbags", "mcap", what="eval --dataset with a bag")
        for row in run_summary(list(dataset), out, model):
            gated = row["gated_share"]
            console.print(f"[bold]{row['input']}[/]: {row['frames']} frames over {row['duration_s']:.1f} s")
            console.print(
                f"  occupied only under validity gating (suppressed by DRM-RGF): {row['vg_only_final']} cells "
                f"in the final map, {row['vg_only_ever']} ever; only under DRM-RGF: {row['drm_only_final']} / "
                f"{row['drm_only_ever']} ({row['cell_m'] * 100:.0f} cm cells)"
            )
            fl = row["flickering_cells"]
            console.print(
                f"  flickering cells (occupied state changed >= {FLICKER_CHANGES} times): DRM-RGF "
                f"{fl['drm_rgf']}, validity gating {fl['validity_gating']}"
            )
            console.print(
                f"  gated share: {'n/a' if gated is None else f'{100 * gated:.1f} %'} of valid depth pixels; "
                f"degraded: {row['degraded_frames']} frames ({100 * row['degraded_share']:.1f} %, "
                f"{row['degraded_s']:.1f} s)"
            )
            console.print(f"  both maps: {row['picture']}")
        console.print(f"wrote {out / 'summary.json'}")
        return
    if dataset:
        from glareguard.evaluation.dataset import run_dataset_evaluation

        res = run_dataset_evaluation(dataset, out, model, command)
        table = Table(title="Recordings: costmap-level metrics")
        for col in ("recording", "method", "FOR", "FSR", "obstacle recall", "hole %", "spike %", "RMSE m"):
            table.add_column(col)
        for row in res["rows"]:
            table.add_row(
                row["recording"],
                row["method"],
                *(
                    f"{row[k]:.3f}" if row[k] is not None else "n/a"
                    for k in ("FOR", "FSR", "obstacle_recall")
                ),
                *(
                    f"{row[k]:.2f}" if row[k] is not None else "n/a"
                    for k in ("hole_rate", "spike_rate", "rmse_m")
                ),
            )
        console.print(table)
        console.print(f"wrote {out / 'report.md'} and {out / 'results.json'}")
        return
    if cameras is not None:
        from glareguard.evaluation.jobs import trial_rig

        trial_rig(cameras)  # ConfigError naming the rig for a count it does not have
    prof = get_profile(profile, workers=workers, cameras=cameras)
    if compare_cameras is not None:
        _compare_cameras(console, prof, out, model, command, compare_cameras, methods, trials, deadline)
        return
    from glareguard.evaluation.evaluate import run_evaluation

    results = run_evaluation(prof, out, model, command, _deadline(deadline), ablation_dir)
    table = Table(title=f"Table V (profile {prof.name})")
    for col in (
        "level",
        "method",
        "FOR",
        "FSR",
        "obst. recall",
        "stops/10 m",
        "success %",
        "collisions",
        "N",
    ):
        table.add_column(col)
    for lv, row in results["table_v"].items():
        for m, s in row.items():
            table.add_row(
                lv,
                m,
                *(f"{s[k]:.3f}" if s[k] is not None else "n/a" for k in ("FOR", "FSR", "obstacle_recall")),
                f"{s['stops_per_10m']:.2f}" if s["stops_per_10m"] is not None else "n/a",
                f"{s['success']:.1f}",
                str(s["collisions"]),
                str(s["trials"]),
            )
    console.print(table)
    failed = [c for c in results["honesty"] if not c["passed"]]
    for c in results["honesty"]:
        style = "green" if c["passed"] else "bold red"
        console.print(f"[{style}]{'PASS' if c['passed'] else 'FAIL'}[/] {c['check']}: {c['value']}")
    console.print(f"wrote {out / 'report.md'} and {out / 'results.json'}")
    if failed:
        console.print(
            f"[bold red]{len(failed)} honesty check(s) FAILED: the simulator must change, not the metric.[/]"
        )
        raise typer.Exit(3)


def _compare_cameras(
    console: Console,
    prof: EvalProfile,
    out: Path,
    model: Path | None,
    command: str,
    counts_text: str,
    methods: str | None,
    trials: int | None,
    deadline: str | None,
) -> None:
    from glareguard.evaluation.multicam import STUDY_METHODS, parse_camera_counts, run_camera_study

    counts = parse_camera_counts(counts_text)
    if trials is not None:
        check_positive(trials=trials)
    names = tuple(m.strip() for m in methods.split(",") if m.strip()) if methods else STUDY_METHODS
    res = run_camera_study(prof, out, model, command, counts, names, trials, _deadline(deadline))
    table = Table(title=f"Cameras at L2 (profile {prof.name})")
    for col in (
        "method",
        "rig",
        "success %",
        "collisions",
        "obst. recall",
        "FOR",
        "stops/10 m",
        "s/trial",
        "N",
    ):
        table.add_column(col)
    for row in res["settings"]:
        table.add_row(
            row["method"],
            "+".join(row["rig"]),
            "n/a" if row["success"] is None else f"{row['success']:.1f}",
            str(row["collisions"]),
            *("n/a" if row[k] is None else f"{row[k]:.3f}" for k in ("obstacle_recall", "FOR")),
            "n/a" if row["stops_per_10m"] is None else f"{row['stops_per_10m']:.2f}",
            "n/a" if row["wall_s_per_trial"] is None else f"{row['wall_s_per_trial']:.0f}",
            str(row["trials"]),
        )
    console.print(table)
    console.print(f"wrote {out / 'multicam.json'}")


def _deadline(hhmm: str | None) -> float | None:
    """Unix time of the next UTC HH:MM (today, or tomorrow when already past)."""
    if hhmm is None:
        return None
    import datetime as dt

    from glareguard.errors import ConfigError

    try:
        h, m = (int(v) for v in hhmm.split(":"))
        now = dt.datetime.now(dt.UTC)
        at = now.replace(hour=h, minute=m, second=0, microsecond=0)
    except ValueError as exc:
        raise ConfigError(f"--deadline must be HH:MM (UTC), got {hhmm!r}") from exc
    if at <= now:
        at += dt.timedelta(days=1)
    return at.timestamp()


def register(app: typer.Typer, bench_app: typer.Typer) -> None:
    """Add ``glareguard eval``."""
    app.command("eval")(eval_cmd)
