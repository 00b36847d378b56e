"""Service commands: ``glareguard up`` (the main job), ``glareguard service NAME``, ``glareguard schemas
generate`` and ``glareguard bench pipeline``. Heavy modules are imported inside the commands."""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console

console = Console()
schemas_app = typer.Typer(
    help="The wire contract: generated JSON Schema and AsyncAPI documents.", no_args_is_help=True
)


def _parse_service_sets(items: list[str]) -> dict[str, list[str]]:
    from glareguard.errors import ConfigError
    from glareguard.launch.registry import SERVICES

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
    duration: Annotated[
        float | None,
        typer.Option(min=0.0, help="stop SECONDS after every service is up (default: until Ctrl-C)"),
    ] = None,
    robot_id: Annotated[str, typer.Option(help="robot id in every key expression")] = "robot",
    router: Annotated[
        str, typer.Option(help="Zenoh endpoint this process listens on")
    ] = "tcp/127.0.0.1:7447",
    monitor_host: Annotated[str, typer.Option(help="monitor bind address")] = "127.0.0.1",
    monitor_port: Annotated[int, typer.Option(help="monitor HTTP port")] = 8080,
    scene: Annotated[str, typer.Option(help="simulated scene: corridor | glass | window")] = "corridor",
    glare: Annotated[str, typer.Option(help="glare level: L0 | L1 | L2")] = "L2",
    rate: Annotated[float, typer.Option(help="source frame rate (Hz)")] = 30.0,
    cameras: Annotated[
        int,
        typer.Option(
            min=1, max=4, help="simulated rig: front, left, right, rear cameras (the first N), each at --rate"
        ),
    ] = 1,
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
    realtime: Annotated[
        bool,
        typer.Option(
            help="with --source: pace by the recording's timestamps like a camera (frames may be skipped) "
            "instead of processing every frame"
        ),
    ] = False,
    loop: Annotated[bool, typer.Option(help="with --source: start the input again at its end")] = False,
    ros_source: Annotated[
        bool,
        typer.Option(
            "--ros-source",
            help="take depth, colour, CameraInfo and TF from a live ROS 2 robot over rmw_zenoh "
            "(source kind ros: deploy/source.yaml's ros section, e.g. --set 'source:ros.connect=[...]')",
        ),
    ] = False,
    on_exit: Annotated[
        str, typer.Option(help="a service that dies after start-up: restart | report | stop")
    ] = "restart",
) -> None:
    """Run source + reliability + fusion + monitor on this host (simulated corridor at L2, shipped model).

    With --source, every frame of the input is processed (the source keeps pace with the slowest
    stage) and `up` ends at the end of the input with a summary; --realtime keeps camera timing.
    """
    import signal

    from glareguard.errors import ConfigError

    if on_exit not in ("restart", "report", "stop"):
        raise ConfigError(f"--on-exit {on_exit!r}: choose restart, report or stop")

    from glareguard.launch.registry import START_ORDER
    from glareguard.launch.supervisor import Supervisor, UpOptions, default_config_dir

    user_sets = set_ or []
    overrides = _parse_service_sets(user_sets)
    origins: dict[str, dict[str, str]] = {}
    for item in user_sets:
        name, _, rest = item.partition(":")
        origins.setdefault(name, {})[rest.partition("=")[0].strip()] = f"--set {item}"
    origins.setdefault("source", {}).update(
        {"sim.scene": "--scene", "sim.glare": "--glare", "rate_hz": "--rate", "sim.rig_cameras": "--cameras"}
    )
    origins.setdefault("monitor", {}).update({"host": "--monitor-host", "port": "--monitor-port"})
    from glareguard.extras import require

    if ros:
        require("ros", "rosbags", what="up --ros")
    if foxglove:
        require("ros", "foxglove", what="up --foxglove")
    if source is not None and source.exists() and not (source / "depth.txt").is_file():
        require("ros", "rosbags", "mcap", what="up --source with a bag or MCAP file")
    if ros_source:
        if source is not None:
            raise ConfigError("--ros-source and --source both name the input; choose one")
        require("ros", "rosbags", what="up --ros-source")
        overrides.setdefault("source", [])[:0] = ["kind=ros"]
        origins["source"].setdefault("kind", "--ros-source")
    services: tuple[str, ...] = START_ORDER
    if foxglove or ros:
        services = (*START_ORDER, "ros")
        overrides.setdefault("ros", [])[:0] = [
            f"ros.enabled={str(ros).lower()}",
            f"foxglove.enabled={str(foxglove).lower()}",
        ]
    replay = source is not None
    if source is not None:
        from glareguard.services.source.replay import source_kind

        if not source.exists():
            raise ConfigError(f"--source {source}: no such file or folder")
        lossless = not realtime
        overrides.setdefault("source", [])[:0] = [
            f"kind={source_kind(source)}",
            f"recording.path={source.resolve()}",
            f"recording.loop={str(loop).lower()}",
            f"recording.realtime={str(realtime).lower()}",
            f"flow={'lossless' if lossless else 'free'}",
        ]
        for key in ("kind", "recording.path"):
            origins["source"].setdefault(key, "--source")
        origins["source"].setdefault("recording.loop", "--loop")
        if lossless:
            overrides.setdefault("fusion", [])[:0] = ["pairing=lossless"]
            overrides.setdefault("reliability", [])[:0] = ["frame_buffer=2"]  # = the source's flow_window
    opts = UpOptions(
        services=services,
        robot_id=robot_id,
        router=router,
        monitor_host=monitor_host,
        monitor_port=monitor_port,
        scene=scene,
        glare=glare,
        rate_hz=rate,
        cameras=cameras,
        config_dir=config_dir or default_config_dir(),
        overrides=overrides,
        log_dir=log_dir,
        origins=origins,
        on_exit=on_exit,  # type: ignore[arg-type]
    )
    stop = {"now": False}

    def on_signal(signum: int, frame: object) -> None:
        stop["now"] = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    t0 = time.monotonic()
    console.print(f"[bold]glareguard up[/]: starting {', '.join(services)} (zenoh router on {router})")
    with Supervisor(opts) as sup:
        if "monitor" in services and not sup.monitor_answers():
            from glareguard.errors import ServiceError

            raise ServiceError(
                f"the monitor started but {sup.monitor_url()}/health does not answer as this pipeline's "
                f"(another server on port {monitor_port}?); logs in {sup.log_dir}"
            )
        console.print(
            f"[bold]glareguard up[/]: ready in {time.monotonic() - t0:.1f} s; monitor {sup.monitor_url()}, "
            f"costmaps on glareguard/{robot_id}/costmap, logs in {sup.log_dir}"
        )
        t_ready = time.monotonic()
        ended = _watch(sup, stop, duration, t_ready, replay)
        run_s = time.monotonic() - t_ready
        console.print("stopping services…")
    _summary(sup, ended, time.monotonic() - t0, run_s)


def _watch(sup: Any, stop: dict[str, bool], duration: float | None, t0: float, replay: bool) -> str:
    """Show the status line until Ctrl-C, --duration or the end of the input; why it ended."""
    from rich.live import Live

    from glareguard.errors import ServiceError

    restarts: dict[str, int] = {}
    try:
        with Live(console=console, refresh_per_second=4, transient=False) as live:
            while not stop["now"] and (duration is None or time.monotonic() - t0 < duration):
                for name, code in sup.poll():
                    if name == "source" and code == 0:
                        sup.drain_costmaps()
                        src = sup.heartbeats.get("source")
                        detail = "" if src is None else src[0].detail
                        return detail or ("end of input" if replay else "source finished")
                    why = sup.exit_reason(name, code)
                    console.print(f"[red]{name} exited[/]: {why}", soft_wrap=True)
                    policy = sup.opts.on_exit
                    if policy == "restart" and restarts.get(name, 0) < sup.opts.max_restarts:
                        restarts[name] = restarts.get(name, 0) + 1
                        console.print(f"restarting {name} ({restarts[name]} of {sup.opts.max_restarts})")
                        sup.spawn(name)
                    elif policy != "report":
                        raise ServiceError(f"service {name} exited: {why}")
                live.update(f"[{time.monotonic() - t0:6.1f} s] {sup.status_line()}")
                time.sleep(0.25)  # status refresh cadence
    except ServiceError:
        console.line()  # the error line starts a line of its own after the status line
        raise
    return "stopped" if stop["now"] else "duration reached"


def _without_own_map(counters: dict[str, Any]) -> str:
    """Fusion's frames without their own map, split by what became of them: the heartbeat counts
    them all, including the ones fused with no map at all and the ones never fused, so the bare total
    is not the number of costmaps gated by a reused map."""
    total = counters.get("frames_without_reliability", "?")
    parts = [
        f"{counters.get(key, '?')} {label}"
        for key, label in (
            ("frames_reused_map", "gated by a reused map"),
            ("frames_ungated", "fused ungated"),
            ("frames_not_fused", "not fused"),
        )
    ]
    covered = counters.get("frames_covered", 0)
    # by design, not a shortfall: the reliability service's frame_stride leaves those frames mapless
    by_stride = f", and {covered} gated by the map covering them (frame_stride)" if covered else ""
    return f"{total} frames ({', '.join(parts)}; last heartbeat){by_stride}"


def _summary(sup: Any, ended: str, took_s: float, run_s: float) -> None:
    total, ungated, reused = sup.costmaps_total, sup.costmaps_ungated, sup.costmaps_reused
    share = "none"
    if total:
        share = (
            f"{100 * (total - ungated) / total:.1f} % gated: {total - ungated - reused} by their own "
            f"reliability map, {reused} by a reused one"
        )
    rate = f"{total / run_s:.1f}/s over {run_s:.1f} s" if run_s > 0 else "-"
    src = sup.heartbeats.get("source")
    frames = "?" if src is None else src[0].counters.get("frames_out", "?")
    rel, fus = sup.heartbeats.get("reliability"), sup.heartbeats.get("fusion")
    skipped = "?" if rel is None else rel[0].counters.get("frames_skipped", "?")
    without = "?" if fus is None else _without_own_map(fus[0].counters)
    if ended.startswith(("duration reached", "stopped")):
        # the source was still running: its count is from its last heartbeat (one every 0.5 s), so
        # it lags the costmaps counted up to the end and is not a count of the same frames
        published = f"the source's last heartbeat counted {frames} frames published"
        lead = f"{ended}; {total} costmaps received ({share}, {ungated} ungated, {rate}); {published}; "
    else:
        lead = f"{ended}; {frames} frames published, {total} costmaps received ({share}, {ungated} ungated, {rate}); "
    console.print(
        lead + f"reliability skipped {skipped} frames; fusion had no own map for {without}",
        soft_wrap=True,
    )
    console.print(f"stopped after {took_s:.1f} s")


def service_cmd(
    name: Annotated[str, typer.Argument(help="source | reliability | fusion | monitor")],
    config: Annotated[Path | None, typer.Option(help="settings file, e.g. deploy/fusion.yaml")] = None,
    set_: Annotated[
        list[str] | None, typer.Option("--set", help="key.sub=value override (repeatable)")
    ] = None,
    log_level: Annotated[str, typer.Option(help="python log level")] = "INFO",
    parent_pid: Annotated[
        int | None, typer.Option(hidden=True, help="stop when this process is no longer the parent")
    ] = None,
    origins: Annotated[
        str | None, typer.Option(hidden=True, help="JSON {key: flag} naming where overrides came from")
    ] = None,
) -> None:
    """Run one service in this process until SIGINT/SIGTERM."""
    import json
    import os

    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from glareguard.launch.service import load_service_settings, run_service

    logging.basicConfig(level=log_level.upper(), format="%(asctime)s %(name)s %(levelname)s %(message)s")
    where: dict[str, str] = json.loads(origins) if origins else {}
    settings = load_service_settings(name, config, set_ or [], where)
    run_service(name, settings, config=config, overrides=set_ or [], origins=where, parent_pid=parent_pid)


def schemas_generate_cmd(
    check: Annotated[bool, typer.Option(help="only check that the committed files are up to date")] = False,
    out: Annotated[Path | None, typer.Option(help="folder to write to (default: schemas/)")] = None,
) -> None:
    """Write (or --check) schemas/*.schema.json and schemas/asyncapi.yaml from the message models."""
    from glareguard.errors import SchemaError
    from glareguard.schemas.generate import SCHEMA_DIR, drift, write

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
    cameras: Annotated[
        str,
        typer.Option(
            help="rig sizes, e.g. 1,2,3,4: each run quiet and with one busy loop, RATE per camera, "
            "DURATION each (instead of the main run and the ramp)"
        ),
    ] = "",
) -> None:
    """All services on this host: end-to-end latency, drops and CPU share at RATE, then the highest sustained rate."""
    from glareguard.extras import require

    require("bench")
    if cameras.strip():
        from glareguard.bench.pipeline import run_cameras_bench
        from glareguard.errors import ConfigError

        try:
            counts = [int(c) for c in cameras.split(",") if c.strip()]
        except ValueError as exc:
            raise ConfigError(f"--cameras {cameras!r}: a comma-separated list of 1..4") from exc
        if not counts or any(not 1 <= c <= 4 for c in counts):
            raise ConfigError(f"--cameras {cameras!r}: each rig size must be 1..4")
        run_cameras_bench(
            out, counts, rate, duration, warmup, console, _parse_service_sets(set_ or []), prerender
        )
        return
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


def bench_overload_cmd(
    out: Annotated[Path, typer.Option(help="JSON report")] = Path("bench-overload.json"),
    options: Annotated[
        str, typer.Option(help="fusion overload options to compare: fuse, drop, reuse, reuse+2threads")
    ] = "fuse,drop,reuse",
    busy: Annotated[int, typer.Option(min=0, help="busy-loop processes (one core each) for the load")] = 1,
    rate: Annotated[float, typer.Option(min=1.0, help="source rate (Hz)")] = 30.0,
    duration: Annotated[float, typer.Option(min=5.0, help="measured seconds per option")] = 30.0,
    warmup: Annotated[float, typer.Option(min=0.0, help="seconds discarded per option")] = 5.0,
    scene: Annotated[str, typer.Option(help="simulated scene: corridor | glass | window")] = "corridor",
    glare: Annotated[str, typer.Option(help="glare level: L0 | L1 | L2")] = "L2",
    prerender: Annotated[int, typer.Option(min=2, help="simulated frames of the trajectory")] = 60,
    score_every: Annotated[int, typer.Option(min=1, help="score every N-th costmap against the truth")] = 10,
) -> None:
    """Fusion's overload options under the same CPU load: gated share, costmap rate, FOR, latency."""
    from glareguard.bench.overload import run_overload_bench

    run_overload_bench(
        out,
        [o.strip() for o in options.split(",") if o.strip()],
        busy,
        rate,
        duration,
        warmup,
        scene,
        glare,
        prerender,
        score_every,
        console,
    )


def register(app: typer.Typer, bench_app: typer.Typer) -> None:
    app.command("up")(up_cmd)
    app.command("service")(service_cmd)
    schemas_app.command("generate")(schemas_generate_cmd)
    app.add_typer(schemas_app, name="schemas")
    bench_app.command("pipeline")(bench_pipeline_cmd)
    bench_app.command("overload")(bench_overload_cmd)
