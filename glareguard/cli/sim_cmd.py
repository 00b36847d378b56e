"""CLI of the simulator area: ``glareguard sim``, ``sim stats``, ``sim corpus``, ``bench sim``."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer

from glareguard.cli.app import check_out_file, check_positive, prepare_out_dir, write_out_text

if TYPE_CHECKING:
    from glareguard.camera import Intrinsics

_SCENE_HELP = "corridor | glass | window"
_LEVEL_HELP = "L0 | L1 | L2"


def _progress(description: str, total: int):  # type: ignore[no-untyped-def]
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    prog = Progress(
        TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn()
    )
    task = prog.add_task(description, total=total)
    return prog, task


def _intrinsics(width: int, height: int) -> Intrinsics:
    """The D435 intrinsics at ``width`` x ``height`` (scaled from 848x480); InputError unless positive."""
    from glareguard.camera import D435_848x480

    check_positive(width=width, height=height)
    return D435_848x480 if (width, height) == (848, 480) else D435_848x480.scaled(width, height)


def register(app: typer.Typer, bench_app: typer.Typer) -> None:
    """Add the simulator commands."""
    sim_app = typer.Typer(
        help="Glare simulator: write a TUM RGB-D recording (default), calibration stats, training corpus.",
        invoke_without_command=True,
        no_args_is_help=False,
    )
    app.add_typer(sim_app, name="sim")

    @sim_app.callback(invoke_without_command=True)
    def sim_record(
        ctx: typer.Context,
        scene: str = typer.Option("corridor", "--scene", help=_SCENE_HELP),
        glare: str = typer.Option("L1", "--glare", help=_LEVEL_HELP),
        frames: int = typer.Option(300, "--frames", help="Number of frames (30 FPS)."),
        seed: int = typer.Option(0, "--seed", help="Seed of scene, trajectory and glare."),
        out: Path | None = typer.Option(None, "--out", help="Recording folder to create."),
        overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing recording."),
        width: int = typer.Option(848, "--width", help="Image width (intrinsics scaled from 848x480)."),
        height: int = typer.Option(480, "--height", help="Image height."),
        camera_height: float = typer.Option(0.3, "--camera-height", help="Camera mount height (m)."),
        camera_pitch: float = typer.Option(
            -10.0, "--camera-pitch", help="Camera pitch (deg, negative = down)."
        ),
        cameras: int = typer.Option(
            1,
            "--cameras",
            help="Cameras of the standard rig (front, left, right, rear): 1 writes a TUM recording, "
            "2-4 a rig recording (rig.yaml and one TUM recording per camera).",
        ),
    ) -> None:
        """Drive the robot along a collision-free trajectory and write a TUM RGB-D recording to --out
        (with --cameras 2-4, a rig recording of the first N cameras of the standard rig)."""
        if ctx.invoked_subcommand is not None:
            return
        from rich.console import Console

        from glareguard.errors import InputError
        from glareguard.sim.sequence import check_choice, record_sequence

        check_choice(scene, glare)
        check_positive(frames=frames)
        if seed < 0:
            raise InputError(f"--seed must be >= 0, got {seed}")
        if out is None:
            raise InputError(
                "--out DIR is required to write a recording (or use a subcommand: stats, corpus)"
            )
        if not 1 <= cameras <= 4:
            raise InputError(f"--cameras must be 1-4 (front, left, right, rear), got {cameras}")
        k = _intrinsics(width, height)
        if cameras > 1:
            from glareguard.services.source.settings import STANDARD_RIG
            from glareguard.sim.sequence import record_rig_sequence

            rig = STANDARD_RIG[:cameras]
            prog, task = _progress(f"{scene} {glare} x{cameras}", frames * cameras)
            with prog:
                path = record_rig_sequence(
                    out,
                    scene,
                    glare,
                    frames,
                    rig,
                    seed=seed,
                    intrinsics=k,
                    overwrite=overwrite,
                    progress=lambda i: prog.update(task, completed=i + 1),
                    camera_height_m=camera_height,
                    camera_pitch_deg=camera_pitch,
                )
            Console().print(
                f"wrote {frames} frames x {cameras} cameras ({', '.join(c.id for c in rig)}) to {path}"
            )
            return
        prog, task = _progress(f"{scene} {glare}", frames)
        with prog:
            path = record_sequence(
                out,
                scene,
                glare,
                frames,
                seed=seed,
                intrinsics=k,
                overwrite=overwrite,
                progress=lambda i: prog.update(task, completed=i + 1),
                camera_height_m=camera_height,
                camera_pitch_deg=camera_pitch,
            )
        Console().print(f"wrote {frames} frames to {path}")

    @sim_app.command("stats")
    def sim_stats(
        scene: str = typer.Option("all", "--scene", help=_SCENE_HELP + " | all"),
        glare: str = typer.Option("all", "--glare", help=_LEVEL_HELP + " | all"),
        frames: int = typer.Option(60, "--frames", help="Frames per sequence."),
        sequences: int = typer.Option(1, "--sequences", help="Sequences per scene and level."),
        seed: int = typer.Option(0, "--seed", help="First seed."),
        json_out: Path | None = typer.Option(None, "--json", help="Also write the table as JSON."),
        width: int = typer.Option(848, "--width", help="Image width (targets are for 848x480)."),
        height: int = typer.Option(480, "--height", help="Image height."),
    ) -> None:
        """Hole rate, spike rate and RMSE against Table III, per scene and pooled per level."""
        from rich.console import Console
        from rich.table import Table

        from glareguard import metrics
        from glareguard.errors import InputError
        from glareguard.sim.corruption.profile import GLARE_LEVELS
        from glareguard.sim.scenes import SCENES
        from glareguard.sim.stats import TARGETS, CellStats, run_stats

        scenes = list(SCENES) if scene == "all" else [scene]
        levels = list(GLARE_LEVELS) if glare == "all" else [glare]
        for s in scenes:
            if s not in SCENES:
                raise InputError(f"unknown scene {s!r}; choose one of {', '.join(SCENES)} or all")
        for lv in levels:
            if lv not in GLARE_LEVELS:
                raise InputError(
                    f"unknown glare level {lv!r}; choose one of {', '.join(GLARE_LEVELS)} or all"
                )
        if frames < 1 or sequences < 1 or seed < 0:
            raise InputError("--frames and --sequences must be >= 1 and --seed >= 0")
        k = _intrinsics(width, height)
        check_out_file(json_out, "--json")
        console = Console(width=max(Console().width, 130))
        results: list[dict[str, Any]] = []
        prog, task = _progress("rendering", frames * sequences * len(scenes) * len(levels))
        with prog:
            for lv in levels:
                pooled = CellStats()
                for s in scenes:
                    c = run_stats(
                        s, lv, frames, seed, sequences, progress=lambda: prog.advance(task), intrinsics=k
                    )
                    pooled = pooled + c
                    results.append(_row(s, lv, c, TARGETS[lv], tol=0.5))
                if len(scenes) > 1:
                    results.append(_row("all", lv, pooled, TARGETS[lv], tol=0.25))
        table = Table(title="Simulated raw D435 depth vs Table III raw rows: value / target (relative error)")
        for col in ("level", "scene", "hole %", "spike %", "RMSE m", "phantom % raw / 5x5 median", "band"):
            table.add_column(col, justify="right")
        for r in results:
            table.add_row(
                str(r["level"]),
                str(r["scene"]),
                f"{100 * r['hole_rate']:.1f} / {100 * r['hole_target']:.1f} ({r['hole_err']:+.0%})",
                f"{100 * r['spike_rate']:.1f} / {100 * r['spike_target']:.1f} ({r['spike_err']:+.0%})",
                f"{r['rmse_m']:.3f} / {r['rmse_target']:.3f} ({r['rmse_err']:+.0%})",
                f"{100 * r['phantom_rate']:.2f} / {100 * r['phantom_median_rate']:.2f}",
                ("ok" if r["within"] else "OUT") + f" ±{r['tolerance']:.0%}",
            )
        console.print(table)
        for key in ("hole_rate", "spike_rate", "rmse_m"):
            console.print(f"[bold]{key}[/]: {metrics.DEFINITIONS[key]}")
        console.print(
            "[bold]phantom[/]: per-frame share of floor pixels whose measured 3-D point lies in the "
            "obstacle band [0.1, 2.0] m (raw, and after a 5x5 median of the depth image)"
        )
        if json_out is not None:
            write_out_text(
                json_out,
                json.dumps(
                    {
                        "frames": frames,
                        "sequences": sequences,
                        "seed": seed,
                        "width": k.width,
                        "height": k.height,
                        "definitions": metrics.DEFINITIONS,
                        "rows": results,
                    },
                    indent=2,
                ),
                "--json",
            )

    @sim_app.command("corpus")
    def sim_corpus(
        out: Path = typer.Option(..., "--out", help="Corpus folder."),
        sequences: int = typer.Option(18, "--sequences", help="Number of sequences (>= 9)."),
        frames: int = typer.Option(300, "--frames", help="Frames per sequence."),
        seed: int = typer.Option(0, "--seed", help="Corpus seed."),
        width: int = typer.Option(848, "--width", help="Image width."),
        height: int = typer.Option(480, "--height", help="Image height."),
        overwrite: bool = typer.Option(False, "--overwrite", help="Rewrite an existing corpus."),
    ) -> None:
        """Sequences across all scenes and levels, split by sequence 70/15/15 (splits.json)."""
        from rich.console import Console

        check_positive(frames=frames)
        k = _intrinsics(width, height)
        from glareguard.sim.corpus import plan_corpus, write_corpus

        entries = plan_corpus(sequences, seed)
        prog, task = _progress("corpus", len(entries) * frames)
        with prog:
            write_corpus(
                out,
                sequences,
                frames,
                seed=seed,
                intrinsics=k,
                overwrite=overwrite,
                progress=lambda e, i: prog.advance(task),
            )
        n = {s: sum(e.split == s for e in entries) for s in ("train", "val", "test")}
        Console().print(
            f"wrote {len(entries)} sequences to {out}: train {n['train']}, val {n['val']}, test {n['test']}"
        )

    @sim_app.command("figures")
    def sim_figures(
        out: Path = typer.Option(
            Path("docs/img"), "--out", help="Folder for sim_L0.png, sim_L2.png, sim_levels.png."
        ),
        seed: int = typer.Option(2, "--seed", help="Sequence seed."),
        index: int = typer.Option(40, "--index", help="Frame index within the sequence."),
    ) -> None:
        """Pictures of L0 and L2 frames (RGB, measured depth, error) for the docs."""
        from rich.console import Console

        from glareguard.errors import InputError
        from glareguard.extras import require

        require("plots")
        if seed < 0 or index < 0:
            raise InputError("--seed and --index must be >= 0")
        prepare_out_dir(out)
        from glareguard.sim.figures import write_doc_figures

        for p in write_doc_figures(out, seed=seed, index=index):
            Console().print(f"wrote {p} ({p.stat().st_size // 1024} KB)")

    @bench_app.command("sim")
    def bench_sim(
        out: Path = typer.Option(..., "--out", help="Write the JSON results here."),
        frames: int = typer.Option(30, "--frames", min=1, help="Timed frames per scene and resolution."),
        seed: int = typer.Option(0, "--seed", min=0, help="Scene and trajectory seed."),
    ) -> None:
        """Frames per second of render + corruption at 848x480 and 320x240, one core."""
        check_out_file(out)  # before the benchmark, not after
        for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "NUMBA_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ.setdefault(var, "1")
        from rich.console import Console
        from rich.table import Table

        from glareguard.bench.sim import RESOLUTIONS, run_sim_bench
        from glareguard.sim.scenes import SCENES

        prog, task = _progress("bench sim", frames * len(SCENES) * len(RESOLUTIONS))
        with prog:
            res = run_sim_bench(frames=frames, seed=seed, progress=lambda: prog.advance(task))
        table = Table(title="Simulator render + corruption, one core")
        for col in ("resolution", "frames", "median ms", "p90 ms", "FPS", "CPU median ms", "CPU FPS"):
            table.add_column(col, justify="right")
        for r in res["results"]:
            table.add_row(
                r["resolution"],
                str(r["frames"]),
                f"{r['median_ms']:.1f}",
                f"{r['p90_ms']:.1f}",
                f"{r['fps']:.1f}",
                f"{r['cpu_median_ms']:.1f}",
                f"{r['cpu_fps']:.1f}",
            )
        Console().print(f"load average (1 min) during the run: {res['load_average_1min']}")
        Console().print(table)
        write_out_text(out, json.dumps(res, indent=2))


def _row(scene: str, level: str, c: object, target: dict[str, float], tol: float) -> dict[str, Any]:
    from glareguard.sim.stats import CellStats

    assert isinstance(c, CellStats)
    d = c.depth
    errs = {
        k: (v / target[k] - 1.0)
        for k, v in (("hole_rate", d.hole_rate), ("spike_rate", d.spike_rate), ("rmse_m", d.rmse_m))
    }
    return {
        "level": level,
        "scene": scene,
        "frames": c.frames,
        "hole_rate": d.hole_rate,
        "hole_target": target["hole_rate"],
        "hole_err": errs["hole_rate"],
        "spike_rate": d.spike_rate,
        "spike_target": target["spike_rate"],
        "spike_err": errs["spike_rate"],
        "rmse_m": d.rmse_m,
        "rmse_target": target["rmse_m"],
        "rmse_err": errs["rmse_m"],
        "phantom_rate": c.phantom_rate,
        "phantom_median_rate": c.phantom_median_rate,
        "tolerance": tol,
        "within": all(abs(e) <= tol for e in errs.values()),
    }
