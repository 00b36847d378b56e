"""ROS 2 / Foxglove commands: ``glareguard import``, ``glareguard record`` and ``glareguard ros ...``.

Heavy imports (rosbags, mcap, foxglove, zenoh) happen inside the commands.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.console import Console
from rich.table import Table

if TYPE_CHECKING:
    from glareguard.bus import Transport

console = Console()
ros_app = typer.Typer(
    help="ROS 2 interop without ROS: rmw_zenoh bridge, graph and topic checks.", no_args_is_help=True
)


def _need(*modules: str) -> None:
    from glareguard.extras import require

    require("ros", *modules)


def _stop_event(duration_s: float | None) -> threading.Event:
    from glareguard.launch.service import install_stop_handlers

    stop = threading.Event()
    install_stop_handlers(stop)  # no lock in the handler (Event.set() there can deadlock)
    if duration_s is not None:
        timer = threading.Timer(duration_s, stop.set)
        timer.daemon = True
        timer.start()
    return stop


def import_cmd(
    bag: Annotated[
        Path, typer.Argument(help="rosbag2 directory (sqlite3 or MCAP storage) or a plain .mcap file")
    ],
    out: Annotated[Path, typer.Option(help="output folder for the TUM-layout (or rig) recording")],
    depth_topic: Annotated[
        str | None, typer.Option(help="depth image topic (default: the one named *depth*)")
    ] = None,
    color_topic: Annotated[str | None, typer.Option(help="colour image topic")] = None,
    camera_info_topic: Annotated[str | None, typer.Option(help="CameraInfo of the depth image")] = None,
    world_frame: Annotated[
        str | None, typer.Option(help="TF frame of the poses (default: root of the TF tree)")
    ] = None,
    sync_tolerance: Annotated[float, typer.Option(help="max |t_depth - t_colour| of a pair, seconds")] = 0.02,
    min_pair_ratio: Annotated[
        float, typer.Option(help="fail if fewer depth frames than this share pair")
    ] = 0.5,
    tf_tolerance: Annotated[
        float, typer.Option(help="max TF extrapolation past the first/last sample, s")
    ] = 0.1,
    camera: Annotated[
        list[str] | None,
        typer.Option(
            help="a rig camera ID=DEPTH_TOPIC[,COLOR_TOPIC[,CAMERA_INFO_TOPIC]] (repeatable, in rig order; "
            "colour and CameraInfo default to the topics beside the depth topic): writes a rig recording, "
            "rig.yaml and one TUM recording per camera"
        ),
    ] = None,
) -> None:
    """Convert a rosbag2 / MCAP bag (depth 16UC1 or 32FC1, colour, CameraInfo, TF) to a TUM recording,
    or with --camera (one per camera) to a rig recording."""
    _need("rosbags", "mcap")
    from glareguard.interop.bags import import_bag

    if camera:
        _import_rig(
            bag,
            out,
            camera,
            depth_topic,
            color_topic,
            camera_info_topic,
            world_frame,
            sync_tolerance,
            min_pair_ratio,
            tf_tolerance,
        )
        return

    with _import_progress() as on_frame:
        summary = import_bag(
            bag,
            out,
            depth_topic=depth_topic,
            color_topic=color_topic,
            camera_info_topic=camera_info_topic,
            world_frame=world_frame,
            sync_tolerance_s=sync_tolerance,
            min_pair_ratio=min_pair_ratio,
            tf_tolerance_s=tf_tolerance,
            on_frame=on_frame,
        )
    table = Table(title=f"imported {bag}")
    table.add_column("item")
    table.add_column("value")
    table.add_row("recording", str(summary.out))
    table.add_row("frames written", str(summary.frames))
    table.add_row("depth / colour messages", f"{summary.depth_frames} / {summary.color_frames}")
    table.add_row("depth topic", summary.topics.depth)
    table.add_row("colour topic", summary.topics.color)
    table.add_row("camera_info topic", summary.topics.camera_info)
    table.add_row("poses", f"{summary.camera_frame} in {summary.world_frame}")
    console.print(table)


@contextmanager
def _import_progress() -> Iterator[Callable[[int, int], None]]:
    """A frames progress bar for an import; yields the importer's ``on_frame(done, total)``."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    with Progress(
        TextColumn("[bold]import"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(), console=console
    ) as progress:
        task = progress.add_task("frames", total=None)

        def on_frame(done: int, total: int) -> None:
            progress.update(task, completed=done, total=total)

        yield on_frame


def _import_rig(
    bag: Path,
    out: Path,
    specs: list[str],
    depth_topic: str | None,
    color_topic: str | None,
    camera_info_topic: str | None,
    world_frame: str | None,
    sync_tolerance: float,
    min_pair_ratio: float,
    tf_tolerance: float,
) -> None:
    from glareguard.errors import InputError
    from glareguard.interop.bags import import_rig, parse_camera_spec

    if depth_topic or color_topic or camera_info_topic:
        raise InputError(
            "--camera names each camera's topics; leave out --depth-topic, --color-topic and --camera-info-topic"
        )
    cameras = [parse_camera_spec(s) for s in specs]
    with _import_progress() as on_frame:
        summary = import_rig(
            bag,
            out,
            cameras,
            world_frame=world_frame,
            sync_tolerance_s=sync_tolerance,
            min_pair_ratio=min_pair_ratio,
            tf_tolerance_s=tf_tolerance,
            on_frame=on_frame,
        )
    table = Table(title=f"imported {bag} as a rig recording: {summary.out}")
    for col in ("camera", "frames", "depth / colour messages", "depth topic", "colour topic", "poses"):
        table.add_column(col)
    for cid, s in summary.cameras.items():
        table.add_row(
            cid,
            str(s.frames),
            f"{s.depth_frames} / {s.color_frames}",
            s.topics.depth,
            s.topics.color,
            f"{s.camera_frame} in {s.world_frame}",
        )
    console.print(table)


def _bus(connect: list[str] | None, listen: list[str] | None, mode: str) -> Transport:
    from glareguard.bus import BusSettings, open_transport

    kwargs: dict[str, object] = {"mode": mode}
    if connect is not None:
        kwargs["connect"] = connect
    if listen is not None:
        kwargs["listen"] = listen
    return open_transport(BusSettings.model_validate(kwargs))


def record_cmd(
    out: Annotated[Path, typer.Option(help="MCAP file to write (must not exist)")],
    robot: Annotated[str, typer.Option(help="robot id whose glareguard topics to record")] = "robot",
    connect: Annotated[list[str] | None, typer.Option(help="bus endpoint to connect to (repeatable)")] = None,
    mode: Annotated[str, typer.Option(help="zenoh mode of this recorder")] = "client",
    duration_s: Annotated[float | None, typer.Option(help="stop after this long (default: Ctrl-C)")] = None,
) -> None:
    """Record every glareguard topic of a robot to MCAP (raw messages + Foxglove-viewable topics)."""
    _need("foxglove")
    from typing import Any

    from glareguard.errors import RecordingError
    from glareguard.services.relay.node import RelaySettings, run_relay

    if out.exists():
        raise RecordingError(f"{out} already exists; choose a new file name")
    bus: dict[str, Any] = {"mode": mode, "listen": []}
    if connect is not None:
        bus["connect"] = connect
    settings = RelaySettings.model_validate(
        {"robot_id": robot, "bus": bus, "ros": {"enabled": False}, "record": str(out)}
    )
    stop = _stop_event(duration_s)

    def ready(*_: Any) -> None:
        console.print(f"recording glareguard/{robot}/** to {out} (Ctrl-C to stop)")

    counts = run_relay(settings, stop, on_ready=ready)
    console.print(f"wrote {out}: {counts['recorded']} messages")


def bridge_cmd(
    config: Annotated[Path | None, typer.Option(help="relay settings, e.g. deploy/ros.yaml")] = None,
    set_: Annotated[
        list[str] | None, typer.Option("--set", help="override, e.g. ros.domain_id=3 (repeatable)")
    ] = None,
    foxglove: Annotated[bool, typer.Option(help="also serve the Foxglove live view")] = False,
    record: Annotated[Path | None, typer.Option(help="also record everything to this MCAP file")] = None,
    duration_s: Annotated[float | None, typer.Option(help="stop after this long (default: Ctrl-C)")] = None,
) -> None:
    """Relay a robot's costmap and slow-down to ROS 2 (rmw_zenoh), optionally to Foxglove and MCAP."""
    from typing import Any

    from glareguard.services.relay.node import RelaySettings, run_relay
    from glareguard.settings import load_settings

    overrides = [
        "ros.enabled=true",
        *(set_ or []),
    ]  # the point of this command; --set ros.enabled=false to drop it
    if foxglove:
        overrides.append("foxglove.enabled=true")
    if record is not None:
        overrides.append(f"record={record}")
    settings = load_settings(RelaySettings, config, overrides)
    if (
        settings.bus.config_file is not None
        and not settings.bus.config_file.is_absolute()
        and config is not None
    ):
        settings.bus.config_file = (config.parent / settings.bus.config_file).resolve()
    if settings.ros.enabled:
        _need("rosbags")
    if settings.foxglove.enabled or settings.record is not None:
        _need("foxglove")
    stop = _stop_event(duration_s)

    def ready(relay: Any, ros: Any, view: Any) -> None:
        where = [f"ROS domain {settings.ros.domain_id}: {ros.costmap_key}"] if ros is not None else []
        if view is not None:
            where.append(f"Foxglove ws://{settings.foxglove.host}:{view.port}")
        if settings.record is not None:
            where.append(f"MCAP {settings.record}")
        console.print(
            f"relaying glareguard/{settings.robot_id} -> " + "; ".join(where or ["nothing (all sinks off)"])
        )

    counts = run_relay(settings, stop, on_ready=ready)
    console.print(f"relayed: {json.dumps(counts)}")


def graph_cmd(
    connect: Annotated[
        list[str], typer.Option(help="zenoh endpoint of the ROS side, e.g. tcp/127.0.0.1:7447")
    ],
    domain: Annotated[int, typer.Option(help="ROS domain id")] = 0,
    timeout_s: Annotated[float, typer.Option()] = 2.0,
) -> None:
    """List ROS 2 nodes and topics of an rmw_zenoh network from their liveliness tokens (no ROS needed)."""
    from glareguard.ros.bridge import open_session, ros_graph, zenoh_config

    session = open_session(zenoh_config("client", connect=connect))
    try:
        tokens = ros_graph(session, domain, timeout_s)
    finally:
        session.close()  # type: ignore[no-untyped-call]
    table = Table(title=f"ROS domain {domain}: {len(tokens)} liveliness tokens")
    for col in ("kind", "node", "topic", "type", "qos"):
        table.add_column(col)
    for tok in tokens:
        parts = tok.split("/")
        kind, node = parts[5], "/".join(p.replace("%", "/") for p in parts[7:9]).replace("//", "/")
        topic, typ, qos = (
            (parts[9].replace("%", "/"), parts[10], parts[12]) if len(parts) >= 13 else ("", "", "")
        )
        table.add_row(kind, node, topic, typ, qos)
    console.print(table)


def echo_cmd(
    connect: Annotated[list[str], typer.Option(help="zenoh endpoint of the ROS side")],
    topic: Annotated[str, typer.Option(help="fully qualified topic")] = "/glareguard/costmap",
    kind: Annotated[str, typer.Option(help="occupancy_grid or speed_limit")] = "occupancy_grid",
    domain: Annotated[int, typer.Option()] = 0,
    distro: Annotated[str, typer.Option(help="jazzy or humble (key hash part)")] = "jazzy",
    count: Annotated[int, typer.Option(help="messages to wait for")] = 1,
    timeout_s: Annotated[float, typer.Option()] = 10.0,
) -> None:
    """Receive a topic with rmw_zenoh's rules (exact key, attachment required) and summarise it."""
    _need("rosbags")
    import numpy as np

    from glareguard.errors import TransportError
    from glareguard.ros import messages as m
    from glareguard.ros.bridge import OCCUPANCY_GRID, SPEED_LIMIT, RmwTopicChecker, open_session, zenoh_config

    decode = m.decode_occupancy_grid if kind == "occupancy_grid" else m.decode_speed_limit
    ros_type = OCCUPANCY_GRID if kind == "occupancy_grid" else SPEED_LIMIT
    session = open_session(zenoh_config("client", connect=connect))
    try:
        checker: RmwTopicChecker[object] = RmwTopicChecker(
            session, domain, topic, ros_type, decode, distro=distro
        )
        t0 = time.monotonic()
        got = checker.wait_for(count, timeout_s)
        for r in got:
            msg = r.message
            if isinstance(msg, m.OccupancyGrid):
                vals, counts = (list(map(int, a)) for a in np.unique(msg.data, return_counts=True))
                desc = f"{msg.info.width}x{msg.info.height} @ {msg.info.resolution:.3f} m, values {dict(zip(vals, counts, strict=True))}"
            else:
                desc = str(msg)
            console.print(f"seq {r.attachment.sequence_number} on {r.key}: {desc}")
        for reason in checker.rejected:
            console.print(f"[yellow]dropped[/]: {reason}")
        checker.close()
    finally:
        session.close()  # type: ignore[no-untyped-call]
    if len(got) < count:
        raise TransportError(
            f"received {len(got)} of {count} messages on {checker.key} in {time.monotonic() - t0:.1f} s"
        )


def play_cmd(
    bag: Annotated[Path, typer.Argument(help="rosbag2 directory or plain .mcap file")],
    listen: Annotated[
        list[str] | None,
        typer.Option(help="zenoh endpoint to listen on, as a robot's rmw_zenohd, e.g. tcp/127.0.0.1:7447"),
    ] = None,
    connect: Annotated[list[str] | None, typer.Option(help="or connect to the ROS side's router")] = None,
    domain: Annotated[int, typer.Option(help="ROS domain id")] = 0,
    distro: Annotated[str, typer.Option(help="jazzy or humble (key hash part)")] = "jazzy",
    rate: Annotated[float, typer.Option(min=0.01, help="pace relative to the recording")] = 1.0,
    loop: Annotated[bool, typer.Option(help="start again at the end")] = False,
    topic: Annotated[list[str] | None, typer.Option(help="only these topics (repeatable)")] = None,
    duration: Annotated[float | None, typer.Option(help="stop after SECONDS")] = None,
) -> None:
    """Publish a bag's topics on rmw_zenoh as the recording robot would (for `source.kind: ros`)."""
    _need("rosbags", "mcap")
    from glareguard.interop.bags import BagReader
    from glareguard.ros.bridge import open_session, zenoh_config
    from glareguard.ros.player import BagPlayer

    reader = BagReader(bag)
    stop = _stop_event(duration)
    session = open_session(zenoh_config("peer", connect=connect or [], listen=listen or []))
    try:
        player = BagPlayer(session, domain, distro=distro)
        try:
            console.print(
                f"playing {bag} on domain {domain} ({', '.join([*(listen or []), *(connect or [])])})"
            )
            stats = player.play(reader, stop, rate=rate, loop=loop, topics=set(topic) if topic else None)
        finally:
            player.close()
    finally:
        session.close()  # type: ignore[no-untyped-call]
    for name, n in sorted(stats.published.items()):
        console.print(f"{name}: {n} messages")
    for skipped in sorted(stats.skipped_types):
        console.print(f"[yellow]not played[/] (no definition): {skipped}")


def bench_ros_cmd(
    out: Annotated[Path, typer.Option(help="JSON report")] = Path("bench-ros.json"),
    reps: Annotated[int, typer.Option(help="calls per codec measurement")] = 200,
    maps: Annotated[int, typer.Option(help="maps sent in the loopback run")] = 100,
    rate: Annotated[float, typer.Option(help="loopback publish rate (Hz)")] = 20.0,
) -> None:
    """OccupancyGrid CDR encode/decode vs rosbags, rmw_zenoh loopback latency, late joiner, Foxglove logging."""
    _need("rosbags")
    from glareguard.bench.ros import run_ros_bench

    run_ros_bench(out, reps, maps, rate, console)


def register(app: typer.Typer, bench_app: typer.Typer) -> None:
    bench_app.command("ros")(bench_ros_cmd)
    app.command("import")(import_cmd)
    app.command("record")(record_cmd)
    ros_app.command("bridge")(bridge_cmd)
    ros_app.command("graph")(graph_cmd)
    ros_app.command("echo")(echo_cmd)
    ros_app.command("play")(play_cmd)
    app.add_typer(ros_app, name="ros")
