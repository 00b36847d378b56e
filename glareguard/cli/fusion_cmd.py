"""CLI of the fusion area: ``glareguard bench fusion``."""

from __future__ import annotations

import json
import os
from pathlib import Path

import typer

from glareguard.cli.app import check_out_file, write_out_text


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
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TaskID,
            TextColumn,
            TimeRemainingColumn,
        )
        from rich.table import Table

        from glareguard.bench.fusion import run_fusion_bench

        console = Console()
        with Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeRemainingColumn(),
            console=console,
        ) as bar:
            tasks: dict[str, TaskID] = {}

            def progress(stage: str, done: int, total: int) -> None:
                if stage not in tasks:
                    tasks[stage] = bar.add_task(stage, total=total)
                bar.update(tasks[stage], completed=done)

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
