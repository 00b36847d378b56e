"""CLI of the fusion area: ``glareguard bench fusion``."""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

import typer

from glareguard.cli.app import check_out_file, write_out_text

if TYPE_CHECKING:
    from rich.console import Console


@contextmanager
def _stage_progress(console: Console) -> Iterator[Callable[[str, int, int], None]]:
    """A rich progress bar per stage; yields the ``progress(stage, done, total)`` the benches call."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TaskID, TextColumn, TimeRemainingColumn

    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
    with Progress(*columns, console=console) as bar:
        tasks: dict[str, TaskID] = {}

        def progress(stage: str, done: int, total: int) -> None:
            if stage not in tasks:
                tasks[stage] = bar.add_task(stage, total=total)
            bar.update(tasks[stage], completed=done)

        yield progress


def register(app: typer.Typer, bench_app: typer.Typer) -> None:
    """Add the fusion commands."""

    @bench_app.command("fusion")
    def bench_fusion(
        out: Path = typer.Option(..., "--out", help="Write the JSON results here."),
        frames: int = typer.Option(100, "--frames", min=2, help="Frames (848x480) to run every method on."),
        octomap_frames: int = typer.Option(10, "--octomap-frames", min=1, help="Frames for OctoMap (slow)."),
        seed: int = typer.Option(0, "--seed", min=0, help="Scene, trajectory and glare seed."),
    ) -> None:
        """Per-frame costmap update: RGF (numba) vs its numpy reference, Open3D TSDF and OctoMap."""
        check_out_file(out)  # before the minutes of benchmarking, not after
        # Single-threaded comparison; must be set before numpy/open3d start their thread pools.
        for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "NUMBA_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ.setdefault(var, "1")
        from rich.console import Console
        from rich.table import Table

        from glareguard.bench.fusion import run_fusion_bench

        console = Console()
        with _stage_progress(console) as progress:
            result = run_fusion_bench(frames, octomap_frames=octomap_frames, seed=seed, progress=progress)

        table = Table(title=f"fusion update per frame, 848x480, {frames} frames")
        for col in ("method", "frames", "median ms", "p99 ms", "note"):
            table.add_column(col, justify="right" if "ms" in col or col == "frames" else "left")
        for name, res in result["results"].items():
            if "skipped" in res:
                table.add_row(name, "-", "-", "-", f"skipped: {res['skipped']}")
                continue
            note = res.get("version", "")
            if "points_per_frame" in res:
                note = f"{note}, {res['points_per_frame']:.0f} points/frame"
            table.add_row(name, str(res["frames"]), f"{res['median_ms']:.2f}", f"{res['p99_ms']:.2f}", note)
        console.print(table)
        ratio = result["rgf_speedup_vs_open3d"]
        console.print(
            f"rgf vs open3d: {ratio:.1f}x faster" if ratio else "rgf vs open3d: open3d skipped",
            f"| identical maps (numba vs numpy): {result['identical_maps_numba_numpy']}",
            f"| goal met: {result['goal']['met']}",
        )
        write_out_text(out, json.dumps(result, indent=2) + "\n")
        console.print(f"wrote {out}")

    @bench_app.command("reliability-stride")
    def bench_reliability_stride(
        out: Path = typer.Option(..., "--out", help="Write the JSON results here."),
        frames: int = typer.Option(150, "--frames", min=2, help="Frames (848x480, 30 FPS) per sequence."),
        strides: str = typer.Option(
            "1,2,3", "--strides", help="Comma-separated frame_stride values, 1 first."
        ),
        scenes: str = typer.Option("corridor,glass,window", "--scenes", help="Comma-separated scenes."),
        seeds: str = typer.Option("0,1", "--seeds", help="Comma-separated scene seeds."),
        model: str = typer.Option("drm_net", "--model", help="Shipped model: drm_net or drm_net_fast."),
    ) -> None:
        """The reliability service's frame_stride: accuracy of gating with an earlier frame's map."""
        from glareguard.errors import InputError

        check_out_file(out)
        try:
            values = [int(v) for v in strides.split(",") if v.strip()]
            seed_values = [int(v) for v in seeds.split(",") if v.strip()]
        except ValueError as exc:
            raise InputError(f"--strides and --seeds must be comma-separated integers: {exc}") from exc
        if model not in ("drm_net", "drm_net_fast"):
            raise InputError(f"--model must be drm_net or drm_net_fast, got {model!r}")
        os.environ.setdefault("NUMBA_NUM_THREADS", "1")
        from rich.console import Console
        from rich.table import Table

        from glareguard.bench.stride import run_stride_accuracy_bench

        console = Console()
        with _stage_progress(console) as progress:
            result = run_stride_accuracy_bench(
                values,
                [v.strip() for v in scenes.split(",") if v.strip()],
                seed_values,
                frames,
                model,
                progress=progress,
            )
        table = Table(title=f"frame_stride, {result['input']}")
        cols = (
            "stride",
            "DRM frames",
            "not fused",
            "AUPRC (stride 1)",
            "F1 (stride 1)",
            "FOR",
            "FSR",
            "recall",
            "occ. lost",
            "added",
        )
        for col in cols:
            table.add_column(col, justify="right")
        for k, r in result["strides"].items():
            table.add_row(
                k,
                f"{100 * r['drm_share_of_frames']:.0f} %",
                str(r["frames_not_fused"]),
                f"{r['auprc']:.3f} ({r['auprc_stride_1_same_frames']:.3f})",
                f"{r['best_f1']:.3f} ({r['best_f1_stride_1_same_frames']:.3f})",
                f"{r['FOR_mean']:.3f}",
                f"{r['FSR_mean']:.3f}",
                f"{r['obstacle_recall_mean']:.3f}",
                f"{r['occupied_lost']:,}",
                f"{r['occupied_added']:,}",
            )
        console.print(table)
        write_out_text(out, json.dumps(result, indent=2) + "\n")
        console.print(f"wrote {out}")

    @bench_app.command("fusion-stride")
    def bench_fusion_stride(
        out: Path = typer.Option(..., "--out", help="Write the JSON results here."),
        frames: int = typer.Option(60, "--frames", min=2, help="Frames (848x480) per stride."),
        strides: str = typer.Option(
            "1,2,3,4", "--strides", help="Comma-separated rgf.pixel_stride values, 1 first."
        ),
        scene: str = typer.Option("corridor", "--scene", help="Simulator scene (corridor, glass, window)."),
        seed: int = typer.Option(0, "--seed", min=0, help="Scene, trajectory and glare seed."),
    ) -> None:
        """rgf.pixel_stride: fusion update time per frame and the final map against stride 1."""
        from glareguard.errors import InputError

        check_out_file(out)
        try:
            values = [int(v) for v in strides.split(",") if v.strip()]
        except ValueError as exc:
            raise InputError(f"--strides must be comma-separated integers, got {strides!r}") from exc
        os.environ.setdefault("NUMBA_NUM_THREADS", "1")
        from rich.console import Console
        from rich.table import Table

        from glareguard.bench.fusion import run_stride_bench

        console = Console()
        with _stage_progress(console) as progress:
            result = run_stride_bench(frames, values, seed=seed, scene=scene, progress=progress)
        table = Table(title=f"rgf.pixel_stride, {result['input']}, {frames} frames")
        cols = (
            "stride",
            "median ms",
            "p99 ms",
            "speed-up",
            "state differs",
            "occupied",
            "lost",
            "added",
            "mean |dp|",
        )
        for col in cols:
            table.add_column(col, justify="right")
        for s, r in result["strides"].items():
            table.add_row(
                s,
                f"{r['median_ms']:.2f}",
                f"{r['p99_ms']:.2f}",
                f"{r['speedup_vs_stride_1']:.2f}x",
                f"{r['cells_state_differs']:,} / {r['cells_seen']:,}",
                f"{r['occupied']:,}",
                f"{r['occupied_lost']:,}",
                f"{r['occupied_added']:,}",
                f"{r['mean_abs_p_diff_seen']:.4f}",
            )
        console.print(table)
        write_out_text(out, json.dumps(result, indent=2) + "\n")
        console.print(f"wrote {out}")
