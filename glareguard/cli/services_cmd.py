"""Service commands: ``glareguard up`` (the main job), ``glareguard service NAME``, ``glareguard schemas
generate`` and ``glareguard bench pipeline``. Heavy modules are imported inside the commands."""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

console = Console()
schemas_app = typer.Typer(
    help="The wire contract: generated JSON Schema and AsyncAPI documents.", no_args_is_help=True
)


def _parse_service_sets(items: list[str]) -> dict[str, list[str]]:
    from glareguard.errors import ConfigError
    from glareguard.launch.service import SERVICES

    out: dict[str, list[str]] = {}
    for item in items:
        name, sep, rest = item.partition(":")
        if not sep or name not in SERVICES or "=" not in rest:
            raise ConfigError(
                f"--set {item!r} must look like SERVICE:key.sub=value with SERVICE in {', '.join(SERVICES)}"
            )
        out.setdefault(name, []).append(rest)
    return out


def up_cmd(
    duration: Annotated[float | None, typer.Option(help="stop after SECONDS (default: until Ctrl-C)")] = None,
    robot_id: Annotated[str, typer.Option(help="robot id in every key expression")] = "robot",
    router: Annotated[
        str, typer.Option(help="Zenoh endpoint this process listens on")
    ] = "tcp/127.0.0.1:7447",
    monitor_host: Annotated[str, typer.Option(help="monitor bind address")] = "127.0.0.1",
    monitor_port: Annotated[int, typer.Option(help="monitor HTTP port")] = 8080,
    scene: Annotated[str, typer.Option(help="simulated scene: corridor | glass | window")] = "corridor",
    glare: Annotated[str, typer.Option(help="glare level: L0 | L1 | L2")] = "L2",
    rate: Annotated[float, typer.Option(help="source frame rate (Hz)")] = 30.0,
    config_dir: Annotated[
        Path | None, typer.Option(help="folder with <service>.yaml (default: deploy/)")
    ] = None,
    set_: Annotated[
        list[str] | None, typer.Option("--set", help="SERVICE:key=value override (repeatable)")
    ] = None,
    log_dir: Annotated[
        Path | None, typer.Option(help="where service logs go (default: a temp folder)")
    ] = None,
    foxglove: Annotated[
        bool, typer.Option(help="also serve a Foxglove live view (ws://127.0.0.1:8765)")
    ] = False,
    ros: Annotated[bool, typer.Option(help="also publish to ROS 2 via rmw_zenoh (deploy/ros.yaml)")] = False,
    source: Annotated[
        Path | None, typer.Option(help="replay a TUM recording, rosbag2 or .mcap instead of the simulator")
    ] = None,
) -> None:
    """Run source + reliability + fusion + monitor on this host (simulated corridor at L2, shipped model)."""
    import signal

    from rich.live import Live

    from glareguard.launch.supervisor import START_ORDER, Supervisor, UpOptions, default_config_dir

    overrides = _parse_service_sets(set_ or [])
    services: tuple[str, ...] = START_ORDER
    if foxglove or ros:
        services = (*START_ORDER, "ros")
        overrides.setdefault("ros", [])[:0] = [
            f"ros.enabled={str(ros).lower()}",
            f"foxglove.enabled={str(foxglove).lower()}",
        ]
    if source is not None:
        from glareguard.interop.replay import source_kind

        overrides.setdefault("source", [])[:0] = [
            f"kind={source_kind(source)}",
            f"recording.path={source.resolve()}",
        ]
    opts = UpOptions(
        services=services,
        robot_id=robot_id,
        router=router,
        monitor_host=monitor_host,
        monitor_port=monitor_port,
        scene=scene,
        glare=glare,
        rate_hz=rate,
        config_dir=config_dir or default_config_dir(),
        overrides=overrides,
        log_dir=log_dir,
    )
    stop = {"now": False}

    def on_signal(signum: int, frame: object) -> None:
        stop["now"] = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    t0 = time.monotonic()
    with Supervisor(opts) as sup:
        console.print(
            f"[bold]glareguard up[/]: zenoh router on {router}, monitor http://{monitor_host}:{monitor_port}, "
            f"costmaps on glareguard/{robot_id}/costmap, logs in {sup.log_dir}"
        )
        with Live(console=console, refresh_per_second=4, transient=False) as live:
            while not stop["now"] and (duration is None or time.monotonic() - t0 < duration):
                for name, code in sup.poll():
                    console.print(f"[red]{name} exited with code {code}[/]: {sup.last_log_line(name)}")
                live.update(f"[{time.monotonic() - t0:6.1f} s] {sup.status_line()}")
                time.sleep(0.25)  # status refresh cadence
        console.print("stopping services…")
    console.print(f"stopped after {time.monotonic() - t0:.1f} s")


def service_cmd(
    name: Annotated[str, typer.Argument(help="source | reliability | fusion | monitor")],
    config: Annotated[Path | None, typer.Option(help="settings file, e.g. deploy/fusion.yaml")] = None,
    set_: Annotated[
        list[str] | None, typer.Option("--set", help="key.sub=value override (repeatable)")
    ] = None,
    log_level: Annotated[str, typer.Option(help="python log level")] = "INFO",
) -> None:
    """Run one service in this process until SIGINT/SIGTERM."""
    import os

    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from glareguard.launch.service import load_service_settings, run_service

    logging.basicConfig(level=log_level.upper(), format="%(asctime)s %(name)s %(levelname)s %(message)s")
    settings = load_service_settings(name, config, set_ or [])
    run_service(name, settings)


def schemas_generate_cmd(
    check: Annotated[bool, typer.Option(help="only check that the committed files are up to date")] = False,
    out: Annotated[Path | None, typer.Option(help="folder to write to (default: schemas/)")] = None,
) -> None:
    """Write (or --check) schemas/*.schema.json and schemas/asyncapi.yaml from the message models."""
    from glareguard.errors import SchemaError
    from schemas.generate import SCHEMA_DIR, drift, write

    folder = out or SCHEMA_DIR
    if check:
        stale = drift(folder)
        if stale:
            raise SchemaError(f"generated wire documents are out of date: {', '.join(stale)}")
        console.print("wire documents are up to date")
        return
    for path in write(folder):
        console.print(f"wrote {path}")


def bench_pipeline_cmd(
    out: Annotated[Path, typer.Option(help="JSON report")] = Path("bench-pipeline.json"),
    rate: Annotated[float, typer.Option(help="source rate of the main run (Hz)")] = 30.0,
    duration: Annotated[float, typer.Option(help="length of the main run (s)")] = 60.0,
    ramp: Annotated[
        str, typer.Option(help="rates (Hz) tried for the highest sustained rate; '' skips")
    ] = "45,60,75,90",
    ramp_duration: Annotated[float, typer.Option(help="length of each ramp step (s)")] = 15.0,
    warmup: Annotated[float, typer.Option(help="seconds discarded before measuring")] = 5.0,
    router: Annotated[str | None, typer.Option(help="Zenoh endpoint (default: a free loopback port)")] = None,
    prerender: Annotated[int, typer.Option(help="simulated frames rendered before the run")] = 60,
    set_: Annotated[
        list[str] | None, typer.Option("--set", help="SERVICE:key=value override (repeatable)")
    ] = None,
) -> None:
    """All services on this host: end-to-end latency, drops and CPU share at RATE, then the highest sustained rate."""
    from glareguard.bench.pipeline import run_pipeline_bench

    rates = [float(r) for r in ramp.split(",") if r.strip()]
    run_pipeline_bench(
        out,
        rate,
        duration,
        rates,
        ramp_duration,
        warmup,
        router,
        console,
        _parse_service_sets(set_ or []),
        prerender,
    )


def register(app: typer.Typer, bench_app: typer.Typer) -> None:
    app.command("up")(up_cmd)
    app.command("service")(service_cmd)
    schemas_app.command("generate")(schemas_generate_cmd)
    app.add_typer(schemas_app, name="schemas")
    bench_app.command("pipeline")(bench_pipeline_cmd)
