"""Run a list of trial specs on worker processes with a rich progress bar; records keyed by spec key.

Workers are separate processes (``multiprocessing`` spawn context) each pinned to one BLAS / ONNX thread,
so ``workers`` = number of cores used. Records already present in ``done`` (a previous partial run) are
not re-run.
"""

from __future__ import annotations

import multiprocessing as mp
import os
from collections.abc import Callable, Iterable
from typing import Any

from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from glareguard.evaluation.jobs import TrialSpec, run_spec


def _init_worker() -> None:
    os.environ["OPENBLAS_NUM_THREADS"] = "1"
    os.environ["OMP_NUM_THREADS"] = "1"


def _run(spec: TrialSpec) -> dict[str, Any]:
    return run_spec(spec)


def run_specs(
    specs: Iterable[TrialSpec],
    workers: int,
    done: dict[str, dict[str, Any]] | None = None,
    on_record: Callable[[dict[str, Any]], None] | None = None,
    description: str = "trials",
) -> dict[str, dict[str, Any]]:
    """Run every spec not in ``done``; returns all records (old and new) by key."""
    records: dict[str, dict[str, Any]] = dict(done or {})
    todo = [s for s in specs if s.key not in records]
    # Longest first: degraded / L2 trials are the slowest; keeps both workers busy to the end.
    todo.sort(key=lambda s: (s.glare != "L2", s.key))
    columns = (
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
    )
    with Progress(*columns) as progress:
        task = progress.add_task(description, total=len(todo))
        if workers <= 1:
            for spec in todo:
                rec = _run(spec)
                records[rec["key"]] = rec
                if on_record is not None:
                    on_record(rec)
                progress.advance(task)
        else:
            ctx = mp.get_context("spawn")
            with ctx.Pool(workers, initializer=_init_worker, maxtasksperchild=200) as pool:
                for rec in pool.imap_unordered(_run, todo, chunksize=1):
                    records[rec["key"]] = rec
                    if on_record is not None:
                        on_record(rec)
                    progress.advance(task)
    return records
