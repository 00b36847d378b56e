"""Run a list of trial specs on worker processes with a rich progress bar; records keyed by spec key.

Workers are separate processes (``multiprocessing`` spawn context) each pinned to one BLAS / ONNX thread,
so ``workers`` = number of cores used. Records already present in ``done`` (a previous partial run) are
not re-run, except a record of a trial that runs a model file (``jobs.model_file``) whose
``model_sha256`` is not that file's now (a model replaced at the same path: the key holds the path,
not the bytes), and a record whose ``settings_sha256`` is not its spec's now (``jobs.settings_sha256``:
a library default changed under the key's overrides), or that predates either field. The trials named
in ``trigger_keys`` (those whose trigger time a table reports) are also run again when their record
measured another degraded-mode trigger than they resolve to now. Those trials are run again and
counted in one line.
"""

from __future__ import annotations

import json
import math
import multiprocessing as mp
import os
import time
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any

from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from glareguard.evaluation.jobs import (
    TrialSpec,
    measured_current_trigger,
    model_file,
    run_spec,
    settings_sha256,
)
from glareguard.services.reliability.model_file import file_sha256


def _init_worker() -> None:
    os.environ["OPENBLAS_NUM_THREADS"] = "1"
    os.environ["OMP_NUM_THREADS"] = "1"


def _run(spec: TrialSpec) -> dict[str, Any]:
    # A failing trial must not kill an hour-long run: it comes back as an error record, which the
    # tables leave out and the report counts.
    try:
        return run_spec(spec)
    except Exception as exc:
        return {"key": spec.key, "error": f"{type(exc).__name__}: {exc}"}


def model_shas(specs: Iterable[TrialSpec]) -> dict[str, str | None]:
    """Spec key -> SHA-256 of the model file its trial runs (None: the file is missing), for the specs
    that run one; each file is read once."""
    by_path: dict[Path, str | None] = {}
    out: dict[str, str | None] = {}
    for spec in specs:
        path = model_file(spec)
        if path is None:
            continue
        if path not in by_path:
            by_path[path] = file_sha256(path) if path.is_file() else None
        out[spec.key] = by_path[path]
    return out


def stale_records(shas: dict[str, str | None], done: dict[str, dict[str, Any]]) -> list[str]:
    """Keys of ``done`` records that ran other bytes than the model file their spec names now
    (``shas`` from ``model_shas``)."""
    return [k for k, sha in shas.items() if k in done and (sha is None or done[k].get("model_sha256") != sha)]


def settings_shas(specs: Iterable[TrialSpec]) -> dict[str, str]:
    """Spec key -> ``jobs.settings_sha256`` of the spec."""
    return {spec.key: settings_sha256(spec) for spec in specs}


def stale_settings(shas: dict[str, str], done: dict[str, dict[str, Any]]) -> list[str]:
    """Keys of ``done`` records made under other settings than their spec resolves to now
    (``shas`` from ``settings_shas``)."""
    return [k for k, sha in shas.items() if k in done and done[k].get("settings_sha256") != sha]


def stale_trigger(
    specs: Iterable[TrialSpec], trigger_keys: frozenset[str], done: dict[str, dict[str, Any]]
) -> list[str]:
    """Keys in ``trigger_keys`` whose ``done`` record measured another trigger (``trigger_settings``)
    than the spec resolves to now."""
    return [
        s.key
        for s in specs
        if s.key in trigger_keys and s.key in done and not measured_current_trigger(s, done[s.key])
    ]


def json_safe(obj: Any) -> Any:
    """``obj`` with NaN / inf floats as None and tuple / dict keys made JSON's (lists, str keys)."""
    if isinstance(obj, float) and (math.isnan(obj) or math.isinf(obj)):
        return None
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    return obj


def run_logged(
    specs: Iterable[TrialSpec],
    workers: int,
    log: Path,
    description: str,
    deadline_unix_s: float | None = None,
    drop_keys: tuple[str, ...] = (),
    trigger_keys: frozenset[str] = frozenset(),
    on_record: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, dict[str, Any]]:
    """``run_specs`` resumable from ``log`` (JSON lines, one record per trial): records already there
    are not run again, and every new record is appended (without ``drop_keys``) as soon as it ends,
    then handed to ``on_record``."""
    done: dict[str, dict[str, Any]] = {}
    if log.exists():
        for line in log.read_text(encoding="utf-8").splitlines():
            if line.strip():
                rec = json.loads(line)
                done[rec["key"]] = rec
    with log.open("a", encoding="utf-8") as fh:

        def save(rec: dict[str, Any]) -> None:
            kept = {k: v for k, v in rec.items() if k not in drop_keys}
            fh.write(json.dumps(json_safe(kept)) + "\n")
            fh.flush()
            if on_record is not None:
                on_record(rec)

        return run_specs(specs, workers, done, save, description, deadline_unix_s, trigger_keys)


def run_specs(
    specs: Iterable[TrialSpec],
    workers: int,
    done: dict[str, dict[str, Any]] | None = None,
    on_record: Callable[[dict[str, Any]], None] | None = None,
    description: str = "trials",
    deadline_unix_s: float | None = None,
    trigger_keys: frozenset[str] = frozenset(),
) -> dict[str, dict[str, Any]]:
    """Run every spec not in ``done`` in the given order; returns all records (old and new) by key.

    With ``deadline_unix_s`` no trial starts after that time (running ones finish), so a table may end
    up with fewer trials than planned; its N column says how many ran.
    """
    specs = list(specs)
    shas = model_shas(specs)
    settings = settings_shas(specs)
    records: dict[str, dict[str, Any]] = {k: v for k, v in (done or {}).items() if "error" not in v}
    stale = list(
        dict.fromkeys(
            stale_records(shas, records)
            + stale_settings(settings, records)
            + stale_trigger(specs, trigger_keys, records)
        )
    )
    for key in stale:
        del records[key]
    todo = [s for s in specs if s.key not in records]

    def allowed() -> bool:
        return deadline_unix_s is None or time.time() < deadline_unix_s

    columns = (
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
    )
    with Progress(*columns) as progress:
        if stale:
            progress.console.print(
                f"{len(stale)} earlier record(s) ran another model file or other settings than "
                "their trial names now (or say not which): run again"
            )
        task = progress.add_task(description, total=len(todo))

        def take(rec: dict[str, Any]) -> None:
            if "error" not in rec:
                if shas.get(rec["key"]) is not None:
                    rec["model_sha256"] = shas[rec["key"]]  # the bytes this run read (model_shas)
                if rec["key"] in settings:
                    rec["settings_sha256"] = settings[rec["key"]]
            records[rec["key"]] = rec
            if "error" in rec:
                progress.console.print(f"[bold red]trial failed[/] {rec['key']}: {rec['error']}")
            if on_record is not None:
                on_record(rec)
            progress.advance(task)

        if workers <= 1:
            for spec in todo:
                if not allowed():
                    break
                take(_run(spec))
        else:
            ctx = mp.get_context("spawn")
            with ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init_worker) as pool:
                queue = iter(todo)
                running: set[Future[dict[str, Any]]] = set()
                while True:
                    while len(running) < workers and allowed():
                        nxt = next(queue, None)
                        if nxt is None:
                            break
                        running.add(pool.submit(_run, nxt))
                    if not running:
                        break
                    finished, running = wait(running, return_when=FIRST_COMPLETED)
                    for fut in finished:
                        take(fut.result())
    return records
