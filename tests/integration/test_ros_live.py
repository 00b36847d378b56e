"""A live ROS 2 robot over rmw_zenoh, end to end, with no ROS installation.

The robot side is written in this file from rmw_zenoh's rules, not with ``glareguard.ros``:

- data keys ``<domain>/<topic without leading '/'>/<pkg>::msg::dds_::<Type>_/<type hash>`` ("Topic:
  `<domain_id>/<topic>/<type>/<hash>`" as third-party rmw_zenoh implementations state it, rmw_zenoh's
  docs/design.md: "ROS 2 publishers are mapped onto Zenoh publishers"), with the REP-2011 hashes of
  ``ros2-pyterfaces`` (an independent hasher), and TRANSIENT_LOCAL (``/tf_static``) "implemented via
  ... a publication cache on the publisher side";
- liveliness tokens ``@ros2_lv/<domain>/<zid>/<nid>/<id>/<kind>/<enclave>/<namespace>/<node>`` plus
  ``/<topic>/<type>/<hash>/<qos>`` for publishers ("When a new publisher is created, a liveliness
  token of type `MP` is sent out"), '/' inside a name as '%', the QoS as rmw_zenoh's
  ``qos_to_keyexpr`` ("<ReliabilityKind>:<DurabilityKind>:<HistoryKind>,<HistoryDepth>:..."), left
  empty where it equals the default;
- the attachment ``zenoh.ext.z_serialize((Int64(seq), Int64(ts), gid))`` on every sample;
- CDR from ``rosbags``' serialiser.

The robot drives a curve (x, y and yaw all change) in front of a wall, publishes depth (16UC1 and
32FC1), colour, CameraInfo, ``/tf`` at another rate and phase than the camera (so poses are
interpolated) and ``/tf_static`` once before glareguard starts (so only the publisher cache can
deliver it). glareguard's real source (kind ``ros``), reliability, fusion and ROS relay services run in
this process on loopback; the costmap must come back on the ROS side in ``odom`` where the robot is.
"""

from __future__ import annotations

import math
import os
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest
import zenoh
import zenoh.ext as zext
from ros2_pyterfaces.core import Sequence, hash_rihs01
from ros2_pyterfaces.core.diagnostic_msgs.msg import DiagnosticArray
from ros2_pyterfaces.core.geometry_msgs.msg import TransformStamped
from ros2_pyterfaces.core.nav_msgs.msg import OccupancyGrid, Odometry
from ros2_pyterfaces.core.sensor_msgs.msg import CameraInfo, Image, PointCloud2

from glareguard.bus import BusSettings
from glareguard.bus.zenoh_transport import ZenohTransport
from glareguard.launch.service import load_service_settings, run_service
from glareguard.schemas import codec, keys
from glareguard.schemas.messages import Costmap, Heartbeat
from glareguard.services.relay.node import run_relay
from tests.integration import _rosbag_factory as bags
from tests.integration.conftest import free_port, wait_for

ROOT = Path(__file__).resolve().parents[2]
RID = "liverobot"
DOMAIN = 0
TF_MESSAGE = {"__typename": "tf2_msgs/msg/TFMessage", "transforms": Sequence(TransformStamped)}
HASHES = {
    "sensor_msgs/msg/Image": hash_rihs01(Image),
    "sensor_msgs/msg/CameraInfo": hash_rihs01(CameraInfo),
    "tf2_msgs/msg/TFMessage": hash_rihs01(TF_MESSAGE),
    "nav_msgs/msg/OccupancyGrid": hash_rihs01(OccupancyGrid),
    "sensor_msgs/msg/PointCloud2": hash_rihs01(PointCloud2),
    "diagnostic_msgs/msg/DiagnosticArray": hash_rihs01(DiagnosticArray),
    "nav_msgs/msg/Odometry": hash_rihs01(Odometry),
}
DEPTH_TOPIC = "/camera/camera/aligned_depth_to_color/image_raw"
COLOR_TOPIC = "/camera/camera/color/image_raw"
INFO_TOPIC = "/camera/camera/aligned_depth_to_color/camera_info"
CAMERA_PERIOD_NS = 100_000_000  # 10 Hz camera
TF_PERIOD_NS = 50_000_000  # 20 Hz odometry, 25 ms out of phase with the camera
TF_PHASE_NS = 25_000_000


def dds_type(ros_type: str) -> str:
    pkg, kind, name = ros_type.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def data_key(topic: str, ros_type: str) -> str:
    return f"{DOMAIN}/{topic.strip('/')}/{dds_type(ros_type)}/{HASHES[ros_type]}"


class RulebookNode:
    """A ROS 2 node's publishers as rmw_zenoh puts them on Zenoh (see the module docstring)."""

    def __init__(self, session: zenoh.Session, name: str) -> None:
        self.session = session
        self.zid = str(session.info.zid())
        self.name = name
        self.entities: list[Any] = [
            session.liveliness().declare_token(f"@ros2_lv/{DOMAIN}/{self.zid}/0/0/NN/%/%/{name}")
        ]
        self.pubs: dict[str, tuple[Any, bytes, list[int]]] = {}

    def advertise(self, topic: str, ros_type: str, latched: bool = False) -> None:
        entity = len(self.entities)
        qos = ":1:,1:,:,:,," if latched else "::,10:,:,:,,"  # transient local depth 1 / depth 10
        token = (
            f"@ros2_lv/{DOMAIN}/{self.zid}/0/{entity}/MP/%/%/{self.name}/{topic.replace('/', '%')}/"
            f"{dds_type(ros_type)}/{HASHES[ros_type]}/{qos}"
        )
        self.entities.append(self.session.liveliness().declare_token(token))
        key = data_key(topic, ros_type)
        if latched:
            pub: Any = zext.declare_advanced_publisher(
                self.session, key, cache=zext.CacheConfig(max_samples=1), publisher_detection=True
            )
        else:
            pub = self.session.declare_publisher(key)
        self.entities.append(pub)
        self.pubs[topic] = (pub, os.urandom(16), [1])

    def put(self, topic: str, ros_type: str, message: Any) -> None:
        pub, gid, seq = self.pubs[topic]
        attachment = zext.z_serialize((zext.Int64(seq[0]), zext.Int64(time.time_ns()), gid))
        seq[0] += 1
        pub.put(bytes(bags.TS.serialize_cdr(message, ros_type)), attachment=attachment)

    def close(self) -> None:
        for e in reversed(self.entities):
            e.undeclare()


# --- the robot's motion and what its camera sees ---------------------------------------------


def base_pose(tau_s: float) -> tuple[float, float, float]:
    """odom -> base_link: x, y (m) and yaw (rad) at ``tau_s`` seconds into the drive.

    The robot goes back and forth (x in [0, 1.2] m, 0.15 m/s at most) rather than straight on: the
    services may take many seconds to start (numba compiles on a cold cache), and a robot that kept
    going would have passed the wall at WALL_X_M by the time the first costmap comes.
    """
    return 0.6 * (1.0 - math.cos(0.25 * tau_s)), 0.2 * math.sin(0.5 * tau_s), 0.25 * math.sin(0.4 * tau_s)


def camera_in_odom(tau_s: float) -> npt.NDArray[np.float64]:
    x, y, yaw = base_pose(tau_s)
    t_odom_base = np.eye(4)
    c, s = math.cos(yaw), math.sin(yaw)
    t_odom_base[:2, :2] = [[c, -s], [s, c]]
    t_odom_base[:2, 3] = [x, y]
    t_base_cam = np.eye(4)
    t_base_cam[:3, :3] = bags.R_BASE_CAM
    t_base_cam[:3, 3] = bags.CAM_OFFSET
    return t_odom_base @ t_base_cam


def depth_seen(pose: npt.NDArray[np.float64]) -> npt.NDArray[np.float32]:
    """Ray-cast z-depth of the floor z = 0 and the wall x = WALL_X_M."""
    u, v = np.meshgrid(np.arange(bags.W, dtype=np.float64), np.arange(bags.H, dtype=np.float64))
    rays = np.stack([(u - bags.CX) / bags.FX, (v - bags.CY) / bags.FY, np.ones_like(u)], -1) @ pose[:3, :3].T
    with np.errstate(divide="ignore", invalid="ignore"):
        t_wall = np.where(rays[..., 0] > 0, (bags.WALL_X_M - pose[0, 3]) / rays[..., 0], np.inf)
        t_floor = np.where(rays[..., 2] < 0, -pose[2, 3] / rays[..., 2], np.inf)
    return np.minimum(t_wall, t_floor).astype(np.float32)


class Robot:
    """Publishes camera and TF at their rates until stopped; remembers every depth stamp it sent."""

    def __init__(self, node: RulebookNode, t0_ns: int, depth_encoding: str) -> None:
        self.node, self.t0_ns, self.encoding = node, t0_ns, depth_encoding
        self.stop = threading.Event()
        self.depth_stamps: list[int] = []
        self.silent_frames = 0  # set by the test: the camera stops for this many frames (a restart)
        self.resumed_ns: int | None = None  # the first depth stamp after the silence
        node.advertise("/tf_static", "tf2_msgs/msg/TFMessage", latched=True)
        for topic, kind in (
            (DEPTH_TOPIC, "sensor_msgs/msg/Image"),
            (COLOR_TOPIC, "sensor_msgs/msg/Image"),
            (INFO_TOPIC, "sensor_msgs/msg/CameraInfo"),
            ("/tf", "tf2_msgs/msg/TFMessage"),
        ):
            node.advertise(topic, kind)
        # the static mount is sent once, before anyone listens: only the publisher cache can serve it
        node.put(
            "/tf_static",
            "tf2_msgs/msg/TFMessage",
            bags._tf(t0_ns, "base_link", bags.CAMERA_FRAME, bags.CAM_OFFSET, bags.Q_BASE_CAM),
        )
        self.thread = threading.Thread(target=self._run, name="robot", daemon=True)

    def _tf(self, stamp: int) -> None:
        x, y, yaw = base_pose((stamp - self.t0_ns) / 1e9)
        q = (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
        self.node.put("/tf", "tf2_msgs/msg/TFMessage", bags._tf(stamp, "odom", "base_link", (x, y, 0.0), q))

    def _camera(self, stamp: int) -> None:
        img = "sensor_msgs/msg/Image"
        depth = depth_seen(camera_in_odom((stamp - self.t0_ns) / 1e9))
        data: npt.NDArray[Any] = (
            np.round(depth * 1000).astype(np.uint16) if self.encoding == "16UC1" else depth
        )
        self.node.put(DEPTH_TOPIC, img, bags._image(stamp, bags.CAMERA_FRAME, data, self.encoding))
        self.node.put(INFO_TOPIC, "sensor_msgs/msg/CameraInfo", bags._camera_info(stamp))
        colour = stamp + 3_000_000  # colour and depth are stamped a few ms apart
        self.node.put(
            COLOR_TOPIC, img, bags._image(colour, "camera_color_optical_frame", bags.rgb(stamp), "rgb8")
        )
        self.depth_stamps.append(stamp)

    def _run(self) -> None:
        next_tf = self.t0_ns + TF_PHASE_NS
        i = 0
        start = time.monotonic_ns()
        while not self.stop.is_set():
            stamp = self.t0_ns + i * CAMERA_PERIOD_NS
            # odometry runs behind the camera: TF up to this stamp is sent after its image
            if self.silent_frames > 0:
                self.silent_frames -= 1  # the driver is restarting: no images, TF goes on
                if self.silent_frames == 0:
                    self.resumed_ns = stamp + CAMERA_PERIOD_NS
            else:
                self._camera(stamp)
            while next_tf <= stamp + CAMERA_PERIOD_NS // 2:
                self._tf(next_tf)
                next_tf += TF_PERIOD_NS
            i += 1
            # the camera's own clock: pacing, as a driver publishes, not a synchronisation wait
            self.stop.wait(max(0.0, (start + i * CAMERA_PERIOD_NS - time.monotonic_ns()) / 1e9))


@contextmanager
def services(
    bus_endpoint: str, ros_endpoint: str, model_path: Path, source: tuple[str, ...] = ()
) -> Iterator[list[BaseException]]:
    """Reliability, fusion, the ROS source and the ROS relay from deploy/*.yaml, each in a thread."""
    wiring = [f"robot_id={RID}", "bus.mode=peer", f"bus.connect=[{bus_endpoint}]", "bus.listen=[]"]
    per_service = {
        "reliability": [f"model_path={model_path}"],
        "fusion": [],
        "source": ["kind=ros", f"ros.connect=[{ros_endpoint}]", "ros.camera_info_timeout_s=60", *source],
    }
    stops: list[threading.Event] = []
    threads: list[threading.Thread] = []
    errors: list[BaseException] = []

    def start(target: Any, *args: Any) -> None:
        stop = threading.Event()

        def body() -> None:
            try:
                target(*args, stop)
            except BaseException as exc:  # reported by the test, not lost in a thread
                errors.append(exc)

        stops.append(stop)
        threads.append(threading.Thread(target=body, daemon=True))
        threads[-1].start()

    for name, extra in per_service.items():
        settings = load_service_settings(name, ROOT / "deploy" / f"{name}.yaml", [*wiring, *extra])
        start(run_service, name, settings)
    relay = load_service_settings(
        "ros", ROOT / "deploy" / "ros.yaml", [*wiring, f"ros.connect=[{ros_endpoint}]"]
    )
    start(lambda stop: run_relay(relay, stop))
    try:
        yield errors
    finally:
        for stop in reversed(stops):
            stop.set()
        for t in threads:
            t.join(timeout=30.0)


def _robot_session(endpoint: str) -> zenoh.Session:
    cfg = zenoh.Config()
    cfg.insert_json5("mode", '"peer"')
    cfg.insert_json5("listen/endpoints", f'["{endpoint}"]')
    cfg.insert_json5("connect/endpoints", "[]")
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("timestamping/enabled", '{"router": true, "peer": true, "client": true}')
    return zenoh.open(cfg)


@pytest.mark.slow
@pytest.mark.timeout(240)
@pytest.mark.parametrize("depth_encoding", ["16UC1", "32FC1"])
def test_live_robot_over_rmw_zenoh_to_costmap_in_odom(model_path: Path, depth_encoding: str) -> None:
    ros_endpoint = f"tcp/127.0.0.1:{free_port()}"
    bus_endpoint = f"tcp/127.0.0.1:{free_port()}"
    robot_session = _robot_session(ros_endpoint)
    node = RulebookNode(robot_session, "camera")
    robot = Robot(node, time.time_ns(), depth_encoding)
    grids: list[tuple[Any, bytes]] = []
    grid_key = data_key("/glareguard/costmap", "nav_msgs/msg/OccupancyGrid")
    grid_sub = robot_session.declare_subscriber(
        grid_key,
        lambda s: grids.append((s.payload.to_bytes(), (s.attachment or zenoh.ZBytes(b"")).to_bytes())),
    )
    outputs: dict[str, list[bytes]] = {"cloud": [], "depth": [], "diagnostics": []}
    output_subs = [
        robot_session.declare_subscriber(
            data_key(topic, ros_type), lambda s, name=name: outputs[name].append(s.payload.to_bytes())
        )
        for name, topic, ros_type in (
            ("cloud", "/glareguard/obstacles", "sensor_msgs/msg/PointCloud2"),
            ("depth", "/glareguard/depth/image_filtered", "sensor_msgs/msg/Image"),
            ("diagnostics", "/diagnostics", "diagnostic_msgs/msg/DiagnosticArray"),
        )
    ]
    hub = ZenohTransport(BusSettings(mode="router", listen=[bus_endpoint], connect=[]))
    costmaps = hub.subscribe(keys.costmap(RID), capacity=64)
    beats = hub.subscribe(keys.status(RID, "source"), capacity=64)
    robot.thread.start()
    try:
        with services(
            bus_endpoint, ros_endpoint, model_path, ("ros.stamps=message", "ros.restart_gap_s=0.5")
        ) as errors:
            fused: list[Costmap] = []
            by_stamp: dict[int, Costmap] = {}

            def three_drm_costmaps() -> bool:
                assert not errors, errors
                for sample in costmaps.drain():
                    cm = codec.decode(sample.payload, Costmap)
                    by_stamp[cm.header.stamp_ns] = cm
                    if cm.method == "drm_rgf" and not cm.fallback:
                        fused.append(cm)
                return len(fused) >= 3

            wait_for(three_drm_costmaps, 150.0, "three drm_rgf costmaps from the live ROS topics", poll_s=0.1)
            robot.silent_frames = 8  # 0.8 s without images: more than restart_gap_s

            def fused_again() -> bool:
                three_drm_costmaps()
                resumed = robot.resumed_ns
                return resumed is not None and any(cm.header.stamp_ns >= resumed for cm in fused)

            wait_for(fused_again, 60.0, "costmaps again after the camera restart", poll_s=0.1)

            def grid_of_a_seen_costmap() -> bool:
                three_drm_costmaps()  # keeps reading the bus, so the grid's costmap is known
                stamps = [
                    bags.TS.deserialize_cdr(p, "nav_msgs/msg/OccupancyGrid").header.stamp for p, _ in grids
                ]
                return any(t.sec * 10**9 + t.nanosec in by_stamp for t in stamps)

            wait_for(
                grid_of_a_seen_costmap,
                30.0,
                "an OccupancyGrid of a known costmap on the ROS side",
                poll_s=0.1,
            )
            graph = [
                str(r.ok.key_expr)
                for r in robot_session.liveliness().get(f"@ros2_lv/{DOMAIN}/**", timeout=5.0)
                if r.ok is not None
            ]
            newest: list[Heartbeat] = []

            def source_counted() -> bool:
                newest.extend(codec.decode(b.payload, Heartbeat) for b in beats.drain())
                c = newest[-1].counters if newest else {}
                return c.get("frames_paired", 0) >= 3 and c.get("camera_restarts", 0) >= 1

            wait_for(source_counted, 30.0, "the source's heartbeat with its live counters", poll_s=0.1)
            last_beat = newest[-1]

            # the relay pairs each frame with its reliability map on its own thread, so the sensor
            # outputs may trail the costmaps: wait for them rather than read whatever has come
            def sensor_outputs() -> bool:
                assert not errors, errors
                return all(outputs.values())

            wait_for(
                sensor_outputs,
                30.0,
                "the filtered depth, the obstacle cloud and the diagnostics on the ROS side",
                poll_s=0.1,
            )
    finally:
        robot.stop.set()
        robot.thread.join(timeout=10.0)
        grid_sub.undeclare()
        for sub in output_subs:
            sub.undeclare()
        hub.close()
        node.close()
        robot_session.close()

    # --- the costmap sits where the bag-like trajectory puts the camera, in odom ----------------
    stamps = np.array(robot.depth_stamps)
    truth = [camera_in_odom((s - robot.t0_ns) / 1e9) for s in stamps]
    truth_xy_yaw = np.array([(p[0, 3], p[1, 3], math.atan2(p[1, 2], p[0, 2])) for p in truth])
    errors_m, errors_rad = [], []
    for cm in fused:
        assert cm.robot_pose is not None
        x, y, yaw = cm.robot_pose
        # ros.stamps=message: the costmap carries its depth image's stamp, so the pose is checked
        # against the pose at exactly that stamp
        k = int(np.flatnonzero(stamps == cm.header.stamp_ns)[0])
        errors_m.append(float(np.hypot(truth_xy_yaw[k, 0] - x, truth_xy_yaw[k, 1] - y)))
        errors_rad.append(abs(math.remainder(yaw - truth_xy_yaw[k, 2], math.tau)))
        # the observed cells lie in front of the camera and not beyond the wall (plus inflation)
        rows, cols = np.nonzero(cm.costs != 255)
        cx = cm.origin_xy_m[0] + (cols + 0.5) * cm.resolution_m
        cy = cm.origin_xy_m[1] + (rows + 0.5) * cm.resolution_m
        heading = np.array([math.cos(yaw), math.sin(yaw)])
        ahead = (cx - x) * heading[0] + (cy - y) * heading[1]
        assert cx.size > 0 and float(np.median(ahead)) > 0.2
        assert float(cx.max()) <= bags.WALL_X_M + 0.8
    # TF is interpolated between 20 Hz samples 25 ms away from each image (the curve makes that not
    # exact, but far below a cell); the newest-sample fallback alone would be off by a cell
    print(
        f"costmap robot_pose vs the published poses: max {max(errors_m) * 1e3:.2f} mm, {max(errors_rad):.4f} rad"
    )
    assert max(errors_m) < 0.001 and max(errors_rad) < 0.002

    # --- what a ROS subscriber gets: its own decoder, attachment by zenoh.ext ------------------
    decoded = [(bags.TS.deserialize_cdr(p, "nav_msgs/msg/OccupancyGrid"), a) for p, a in grids]
    matched = [
        (g, a, by_stamp[g.header.stamp.sec * 10**9 + g.header.stamp.nanosec])
        for g, a in decoded
        if g.header.stamp.sec * 10**9 + g.header.stamp.nanosec in by_stamp
    ]
    assert matched, "no OccupancyGrid carries the stamp of a costmap seen on the bus"
    for grid, attachment, cm in matched:
        seq, ts, gid = zext.z_deserialize(tuple[zext.Int64, zext.Int64, bytes], zenoh.ZBytes(attachment))
        assert int(seq) >= 1 and int(ts) > 0 and len(gid) == 16
        assert grid.header.frame_id == "odom"
        assert (grid.info.width, grid.info.height) == (cm.shape[1], cm.shape[0])
        assert grid.info.resolution == pytest.approx(cm.resolution_m)
        assert (grid.info.origin.position.x, grid.info.origin.position.y) == cm.origin_xy_m

    # --- the outputs for Nav2's own layers: kept points on the wall or the floor, in odom ---------
    cloud = bags.TS.deserialize_cdr(outputs["cloud"][-1], "sensor_msgs/msg/PointCloud2")
    assert cloud.header.frame_id == "odom" and [f.name for f in cloud.fields] == ["x", "y", "z"]
    assert cloud.header.stamp.sec * 10**9 + cloud.header.stamp.nanosec in set(robot.depth_stamps)
    pts = np.frombuffer(bytes(cloud.data), dtype="<f4").reshape(-1, 3)
    assert len(pts) > 0
    on_surface = np.minimum(np.abs(pts[:, 0] - bags.WALL_X_M), np.abs(pts[:, 2]))
    print(f"cloud: {len(pts)} points, max distance to wall or floor {on_surface.max() * 1e3:.1f} mm")
    assert float(on_surface.max()) < 0.01
    depth_msg = bags.TS.deserialize_cdr(outputs["depth"][-1], "sensor_msgs/msg/Image")
    assert depth_msg.encoding == "32FC1" and (depth_msg.width, depth_msg.height) == (bags.W, bags.H)
    gated = np.frombuffer(bytes(depth_msg.data), dtype="<f4")
    assert np.isnan(gated).sum() + np.isfinite(gated).sum() == bags.W * bags.H
    diag = bags.TS.deserialize_cdr(outputs["diagnostics"][-1], "diagnostic_msgs/msg/DiagnosticArray")
    values = {kv.key: kv.value for kv in diag.status[0].values}
    assert {"gated", "degraded", "low_reliability_ratio", "latency_ms.end_to_end"} <= set(values)

    # --- the ROS graph as rmw_zenoh's graph cache parses it ------------------------------------
    subs = [k.split("/") for k in graph if "/MS/" in k]
    seen = {(p[9].replace("%", "/"), p[10], p[11]) for p in subs if len(p) == 13}
    image = ("sensor_msgs::msg::dds_::Image_", HASHES["sensor_msgs/msg/Image"])
    assert (DEPTH_TOPIC, *image) in seen and (COLOR_TOPIC, *image) in seen
    assert ("/tf_static", "tf2_msgs::msg::dds_::TFMessage_", HASHES["tf2_msgs/msg/TFMessage"]) in seen
    pubs = [k.split("/") for k in graph if "/MP/" in k]
    assert any(p[9] == "%glareguard%costmap" and p[11] == HASHES["nav_msgs/msg/OccupancyGrid"] for p in pubs)

    # --- the source counted what a live robot does ---------------------------------------------
    assert last_beat.counters["bad_messages"] == 0 and last_beat.counters["frames_bad"] == 0
    # at least the one made here (a stall of the loaded host longer than restart_gap_s counts too)
    assert last_beat.counters["camera_restarts"] >= 1
    print("source counters:", {k: v for k, v in last_beat.counters.items()})


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_bag_played_over_rmw_zenoh_lands_in_odom_at_the_bags_poses(tmp_path: Path, model_path: Path) -> None:
    """``glareguard ros play``'s player puts a rosbags-written bag on rmw_zenoh in a loop (stamps jump
    back at each start: counted clock jumps); every costmap's pose is the bag's TF pose of a frame."""
    from glareguard.interop.bags import BagReader
    from glareguard.ros.player import BagPlayer

    bag = bags.write_bag(tmp_path / "bag", frames=20)
    ros_endpoint = f"tcp/127.0.0.1:{free_port()}"
    bus_endpoint = f"tcp/127.0.0.1:{free_port()}"
    robot_session = _robot_session(ros_endpoint)
    player = BagPlayer(robot_session, DOMAIN, node_name="player")
    stop_play = threading.Event()
    play = threading.Thread(
        target=player.play, args=(BagReader(bag), stop_play), kwargs={"loop": True}, daemon=True
    )
    hub = ZenohTransport(BusSettings(mode="router", listen=[bus_endpoint], connect=[]))
    costmaps = hub.subscribe(keys.costmap(RID), capacity=64)
    beats = hub.subscribe(keys.status(RID, "source"), capacity=64)
    source = (
        "ros.depth_topic=/camera/aligned_depth_to_color/image_raw",
        "ros.color_topic=/camera/color/image_raw",
        "ros.camera_info_topic=/camera/aligned_depth_to_color/camera_info",
    )
    play.start()
    fused: list[Costmap] = []
    try:
        with services(bus_endpoint, ros_endpoint, model_path, source) as errors:
            newest: list[Heartbeat] = []

            def jumped_and_fused() -> bool:
                assert not errors, errors
                fused.extend(
                    c for c in (codec.decode(x.payload, Costmap) for x in costmaps.drain()) if not c.fallback
                )
                newest.extend(codec.decode(b.payload, Heartbeat) for b in beats.drain())
                return len(fused) >= 5 and bool(newest) and newest[-1].counters.get("clock_jumps", 0) >= 1

            wait_for(jumped_and_fused, 150.0, "costmaps across a loop of the played bag", poll_s=0.1)
    finally:
        stop_play.set()
        play.join(timeout=10.0)
        player.close()
        hub.close()
        robot_session.close()
    counters = newest[-1].counters
    poses = [bags.camera_pose(1_000_000_000 + i * 100_000_000) for i in range(20)]
    truth = np.array([(p[0, 3], p[1, 3], math.atan2(p[1, 2], p[0, 2])) for p in poses])
    worst_m = worst_rad = 0.0
    for cm in fused:
        assert cm.robot_pose is not None
        x, y, yaw = cm.robot_pose
        d = np.hypot(truth[:, 0] - x, truth[:, 1] - y)
        k = int(np.argmin(d))
        worst_m = max(worst_m, float(d[k]))
        worst_rad = max(worst_rad, abs(math.remainder(yaw - truth[k, 2], math.tau)))
    print(
        f"played bag: {len(fused)} costmaps, pose error max {worst_m * 1e3:.3f} mm / {worst_rad:.5f} rad; {counters}"
    )
    assert worst_m < 1e-6 and worst_rad < 1e-6  # TF at the very depth stamps: exact
    assert counters["clock_jumps"] >= 1 and counters["frames_bad"] == 0 and counters["bad_messages"] == 0


def _odometry(stamp: int, tau_s: float) -> Any:
    t = bags.TS.types
    x, y, yaw = base_pose(tau_s)
    pose = t["geometry_msgs/msg/Pose"](
        position=t["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
        orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)),
    )
    zero = t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
    return t["nav_msgs/msg/Odometry"](
        header=bags._header(stamp, "odom"),
        child_frame_id="base_link",
        pose=t["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
        twist=t["geometry_msgs/msg/TwistWithCovariance"](
            twist=t["geometry_msgs/msg/Twist"](linear=zero, angular=zero), covariance=np.zeros(36)
        ),
    )


def test_odometry_instead_of_tf_and_depth_only() -> None:
    """The odom -> base_link pose from nav_msgs/Odometry (no /tf at all), no colour topic: the source's
    frames are posed from the odometry at their stamps, interpolated."""
    from glareguard.services.source.ros_input import RosProvider
    from glareguard.services.source.settings import RosSourceSettings

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    session = _robot_session(endpoint)
    node = RulebookNode(session, "robot")
    t0 = time.time_ns()
    node.advertise("/tf_static", "tf2_msgs/msg/TFMessage", latched=True)
    node.put(
        "/tf_static",
        "tf2_msgs/msg/TFMessage",
        bags._tf(t0, "base_link", bags.CAMERA_FRAME, bags.CAM_OFFSET, bags.Q_BASE_CAM),
    )
    for topic, kind in ((DEPTH_TOPIC, "sensor_msgs/msg/Image"), (INFO_TOPIC, "sensor_msgs/msg/CameraInfo")):
        node.advertise(topic, kind)
    node.advertise("/odom", "nav_msgs/msg/Odometry")
    stop = threading.Event()

    def drive() -> None:
        i = 0
        while not stop.is_set():
            stamp = t0 + i * CAMERA_PERIOD_NS
            depth = np.round(depth_seen(camera_in_odom(i * 0.1)) * 1000).astype(np.uint16)
            node.put(
                DEPTH_TOPIC, "sensor_msgs/msg/Image", bags._image(stamp, bags.CAMERA_FRAME, depth, "16UC1")
            )
            node.put(INFO_TOPIC, "sensor_msgs/msg/CameraInfo", bags._camera_info(stamp))
            for k in (1, 2):  # odometry at 20 Hz, 25 ms and 75 ms after the image
                s = stamp + (2 * k - 1) * TF_PHASE_NS
                node.put("/odom", "nav_msgs/msg/Odometry", _odometry(s, (s - t0) / 1e9))
            i += 1
            stop.wait(0.05)  # a fast camera; pacing only

    thread = threading.Thread(target=drive, daemon=True)
    thread.start()
    cfg = RosSourceSettings(
        connect=[endpoint], color_topic=None, tf_topic="/unused_tf", odometry_topic="/odom", stamps="message"
    )
    provider = RosProvider(cfg)
    try:
        got = []

        def three_frames() -> bool:
            frame = provider.next(timeout_s=0.5)
            if frame is not None:
                got.append(frame)
            return len(got) >= 3

        wait_for(three_frames, 30.0, "three posed depth-only frames")
    finally:
        stop.set()
        thread.join(timeout=10.0)
        provider.close()
        node.close()
        session.close()
    for frame in got:
        assert frame.rgb is None and frame.stamp_ns is not None
        truth = camera_in_odom((frame.stamp_ns - t0) / 1e9)
        assert np.abs(frame.T_world_camera - truth).max() < 1e-3
    assert provider.counters["frames_paired"] >= 3 and provider.counters["bad_messages"] == 0
