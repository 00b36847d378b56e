"""rosbag2 (sqlite3 or MCAP) and plain MCAP files -> RGB-D frames with poses -> TUM-layout recording.

A bag holds ``sensor_msgs/Image`` depth (``16UC1`` millimetres per REP-118, or ``32FC1`` metres),
a colour ``sensor_msgs/Image`` (rgb8, bgr8, rgba8, bgra8, mono8), ``sensor_msgs/CameraInfo`` of the
depth camera and ``tf2_msgs/TFMessage`` on ``/tf`` and ``/tf_static``. Each depth frame is paired
with the colour frame nearest in header time (within ``sync_tolerance_s``) and gets the pose
``T_world_camera`` of its header frame from the TF tree at that time (interpolated between TF
samples). The output is the TUM RGB-D layout of docs/design.md section 2 (depth PNGs in millimetres,
``depth_scale`` 1000), written by ``glareguard.recording.write_recording`` (atomically).

A rig (``import_rig``): several cameras, each a depth (+ colour, CameraInfo) topic set named by camera
id, become a rig recording (``glareguard.recording.rig``: ``rig.yaml`` and one TUM-layout recording
per camera, each with its own camera.yaml and its own camera's poses).

Reading uses the ``rosbags`` package (pure Python, deserialises with the definitions stored in the
bag) and, for MCAP files without ``metadata.yaml``, the ``mcap`` package.
"""

from __future__ import annotations

import bisect
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from glareguard.camera import Intrinsics, quat_to_matrix, slerp
from glareguard.errors import RecordingError
from glareguard.recording import RecordingFrame, write_recording

DEPTH_ENCODINGS = ("16UC1", "mono16", "32FC1")
COLOR_ENCODINGS = ("rgb8", "bgr8", "rgba8", "bgra8", "mono8")
IMAGE_TYPE = "sensor_msgs/msg/Image"
CAMERA_INFO_TYPE = "sensor_msgs/msg/CameraInfo"
TF_TYPE = "tf2_msgs/msg/TFMessage"


# --- reading -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class BagConnection:
    topic: str
    msgtype: str


class BagReader:
    """Messages of a rosbag2 directory (sqlite3 or MCAP storage) or of a plain ``.mcap`` file."""

    def __init__(self, path: Path) -> None:
        path = Path(path)
        if not path.exists():
            raise RecordingError(f"bag {path} does not exist")
        if path.is_file() and (path.parent / "metadata.yaml").exists():
            path = path.parent  # a storage file inside its rosbag2 directory
        self.path = path
        self._plain_mcap = path.is_file()
        if self._plain_mcap and path.suffix != ".mcap":
            raise RecordingError(
                f"{path} is a file but not .mcap; a rosbag2 sqlite3 bag is read as its directory "
                "(the one holding metadata.yaml)"
            )
        if not self._plain_mcap and not (path / "metadata.yaml").exists():
            raise RecordingError(f"{path} is a directory without metadata.yaml, so not a rosbag2 bag")
        self.connections = self._scan_connections()

    def _scan_connections(self) -> list[BagConnection]:
        if self._plain_mcap:
            from mcap.reader import make_reader

            try:
                with self.path.open("rb") as f:
                    summary = make_reader(f).get_summary()
            except Exception as exc:
                raise RecordingError(f"cannot read MCAP file {self.path}: {exc}") from exc
            if summary is None:
                raise RecordingError(f"MCAP file {self.path} has no summary section")
            out = []
            for ch in summary.channels.values():
                schema = summary.schemas.get(ch.schema_id)
                if (
                    ch.message_encoding != "cdr"
                    or schema is None
                    or schema.encoding not in ("ros2msg", "ros2idl")
                ):
                    continue  # not a ROS 2 channel (e.g. foxglove protobuf): ignored
                out.append(BagConnection(ch.topic, schema.name))
            return out
        with self._any_reader() as reader:
            return [BagConnection(c.topic, c.msgtype) for c in reader.connections]

    def _any_reader(self) -> Any:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore

        try:
            # Bags from Humble's rosbag2 store no message definitions; Image, CameraInfo and TFMessage
            # are the same from Humble to Rolling, so the Jazzy store decodes them.
            return AnyReader([self.path], default_typestore=get_typestore(Stores.ROS2_JAZZY))
        except Exception as exc:
            raise RecordingError(f"cannot open rosbag2 bag {self.path}: {exc}") from exc

    def messages(self, topics: set[str]) -> Iterator[tuple[str, int, Any]]:
        """``(topic, log_time_ns, message)`` in log-time order for ``topics``, deserialised."""
        if self._plain_mcap:
            yield from self._mcap_messages(topics)
            return
        try:
            with self._any_reader() as reader:
                conns = [c for c in reader.connections if c.topic in topics]
                for conn, stamp, raw in reader.messages(connections=conns):
                    yield conn.topic, int(stamp), reader.deserialize(raw, conn.msgtype)
        except RecordingError:
            raise
        except Exception as exc:
            raise RecordingError(f"cannot read bag {self.path}: {exc}") from exc

    def raw_messages(self, topics: set[str]) -> Iterator[tuple[str, str, int, bytes]]:
        """``(topic, msgtype, log_time_ns, CDR bytes)`` in log-time order, not deserialised (a replay
        puts the recorded bytes on the wire as they are)."""
        try:
            if self._plain_mcap:
                from mcap.reader import make_reader

                with self.path.open("rb") as f:
                    for schema, channel, message in make_reader(f).iter_messages(topics=sorted(topics)):
                        name = schema.name if schema is not None else ""
                        yield channel.topic, name, int(message.log_time), bytes(message.data)
                return
            with self._any_reader() as reader:
                conns = [c for c in reader.connections if c.topic in topics]
                for conn, stamp, raw in reader.messages(connections=conns):
                    yield conn.topic, conn.msgtype, int(stamp), bytes(raw)
        except RecordingError:
            raise
        except Exception as exc:
            raise RecordingError(f"cannot read bag {self.path}: {exc}") from exc

    def _mcap_messages(self, topics: set[str]) -> Iterator[tuple[str, int, Any]]:
        from mcap.reader import make_reader
        from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

        store = get_typestore(Stores.EMPTY)
        registered: set[str] = set()
        try:
            with self.path.open("rb") as f:
                for schema, channel, message in make_reader(f).iter_messages(topics=sorted(topics)):
                    if schema is None:
                        raise RecordingError(f"MCAP channel {channel.topic} has no schema")
                    if schema.name not in registered:
                        text = schema.data.decode("utf-8")
                        if schema.encoding == "ros2msg":
                            store.register(get_types_from_msg(text, schema.name))
                        else:
                            store.register(get_types_from_idl(text))
                        registered.add(schema.name)
                    yield (
                        channel.topic,
                        int(message.log_time),
                        store.deserialize_cdr(message.data, schema.name),
                    )
        except RecordingError:
            raise
        except Exception as exc:
            raise RecordingError(f"cannot read MCAP file {self.path}: {exc}") from exc


# --- messages -> arrays ------------------------------------------------------------------------


def stamp_ns(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def _image_rows(msg: Any, dtype: npt.DTypeLike, channels: int, topic: str) -> npt.NDArray[Any]:
    dt = np.dtype(dtype).newbyteorder(">" if msg.is_bigendian else "<")
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    row_bytes = width * channels * dt.itemsize
    raw = np.asarray(msg.data, dtype=np.uint8)
    if step < row_bytes or raw.size < step * height:
        raise RecordingError(
            f"{topic}: image {width}x{height} {msg.encoding} has step {step} and {raw.size} bytes, "
            f"needs at least {row_bytes} per row"
        )
    rows = raw[: step * height].reshape(height, step)[:, :row_bytes]
    arr = np.ascontiguousarray(rows).view(dt).reshape(height, width, channels)
    return arr.astype(dt.newbyteorder("="))


def depth_to_metres(msg: Any, topic: str) -> npt.NDArray[np.float32]:
    """Depth image -> float32 (H, W) metres, 0.0 = no measurement (NaN, inf, <= 0 become 0)."""
    enc = str(msg.encoding)
    if enc in ("16UC1", "mono16"):
        mm = _image_rows(msg, np.uint16, 1, topic)[..., 0]
        return (mm.astype(np.float32) / np.float32(1000.0)).astype(np.float32)
    if enc == "32FC1":
        m = _image_rows(msg, np.float32, 1, topic)[..., 0].astype(np.float32)
        return np.where(np.isfinite(m) & (m > 0), m, np.float32(0.0)).astype(np.float32)
    raise RecordingError(
        f"depth topic {topic} has encoding {enc!r}; expected one of {', '.join(DEPTH_ENCODINGS)}"
    )


def color_to_rgb(msg: Any, topic: str) -> npt.NDArray[np.uint8]:
    """Colour image -> uint8 (H, W, 3) RGB."""
    enc = str(msg.encoding)
    if enc not in COLOR_ENCODINGS:
        raise RecordingError(
            f"colour topic {topic} has encoding {enc!r}; expected one of {', '.join(COLOR_ENCODINGS)}"
        )
    channels = {"rgb8": 3, "bgr8": 3, "rgba8": 4, "bgra8": 4, "mono8": 1}[enc]
    img = _image_rows(msg, np.uint8, channels, topic)
    if enc == "mono8":
        img = np.repeat(img, 3, axis=2)
    elif enc.startswith("bgr"):
        img = img[..., 2::-1]
    return np.ascontiguousarray(img[..., :3], dtype=np.uint8)


# --- TF ------------------------------------------------------------------------------------------


@dataclass
class _Edge:
    static: bool
    times: list[int] = field(default_factory=list)
    trans: list[npt.NDArray[np.float64]] = field(default_factory=list)
    quats: list[npt.NDArray[np.float64]] = field(default_factory=list)


class TfBuffer:
    """The TF tree of a bag: static edges are constant, dynamic ones are interpolated in time."""

    def __init__(self, tolerance_s: float = 0.1) -> None:
        self._edges: dict[str, tuple[str, _Edge]] = {}  # child -> (parent, samples)
        self._tol_ns = int(tolerance_s * 1e9)

    def add(self, msg: Any, static: bool) -> None:
        for tf in msg.transforms:
            child = str(tf.child_frame_id).lstrip("/")
            parent = str(tf.header.frame_id).lstrip("/")
            known = self._edges.get(child)
            if known is None or known[0] != parent:
                known = (parent, _Edge(static=static))
                self._edges[child] = known
            edge = known[1]
            t = tf.transform.translation
            r = tf.transform.rotation
            stamp = stamp_ns(tf)
            i = bisect.bisect(edge.times, stamp)
            edge.times.insert(i, stamp)
            edge.trans.insert(i, np.array([t.x, t.y, t.z], dtype=np.float64))
            edge.quats.insert(i, np.array([r.x, r.y, r.z, r.w], dtype=np.float64))

    @property
    def frames(self) -> set[str]:
        return set(self._edges) | {p for p, _ in self._edges.values()}

    def root_of(self, frame: str) -> str:
        seen = {frame}
        while frame in self._edges:
            frame = self._edges[frame][0]
            if frame in seen:
                raise RecordingError(f"TF has a cycle through {frame!r}")
            seen.add(frame)
        return frame

    def _edge_at(self, child: str, t_ns: int) -> npt.NDArray[np.float64]:
        parent, e = self._edges[child]
        if e.static:
            trans, quat = e.trans[-1], e.quats[-1]
        else:
            i = bisect.bisect_left(e.times, t_ns)
            if i < len(e.times) and e.times[i] == t_ns:
                trans, quat = e.trans[i], e.quats[i]
            elif 0 < i < len(e.times):
                a = (t_ns - e.times[i - 1]) / (e.times[i] - e.times[i - 1])
                trans = (1 - a) * e.trans[i - 1] + a * e.trans[i]
                quat = slerp(e.quats[i - 1], e.quats[i], a)
            else:
                j = 0 if i == 0 else len(e.times) - 1
                if abs(e.times[j] - t_ns) > self._tol_ns:
                    raise RecordingError(
                        f"missing TF: {parent!r} -> {child!r} has samples from {e.times[0] / 1e9:.3f} s to "
                        f"{e.times[-1] / 1e9:.3f} s, none within {self._tol_ns / 1e9:.3f} s of {t_ns / 1e9:.3f} s"
                    )
                trans, quat = e.trans[j], e.quats[j]
        out = np.eye(4)
        out[:3, :3] = quat_to_matrix(quat)
        out[:3, 3] = trans
        return out

    def lookup(self, target: str, source: str, t_ns: int) -> npt.NDArray[np.float64]:
        """``T_target_source`` (4x4) at ``t_ns``: maps points in ``source`` into ``target``."""
        out = np.eye(4)
        frame = source
        while frame != target:
            if frame not in self._edges:
                raise RecordingError(
                    f"missing TF: no transform chain from {target!r} to {source!r} "
                    f"(frame {frame!r} has no parent; frames in the bag: {sorted(self.frames) or 'none'})"
                )
            out = self._edge_at(frame, t_ns) @ out
            frame = self._edges[frame][0]
        return out


# --- frames --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BagTopics:
    depth: str
    color: str
    camera_info: str


@dataclass(frozen=True)
class CameraModel:
    """The depth camera's CameraInfo, kept for camera.yaml."""

    frame_id: str
    width: int
    height: int
    k: tuple[float, ...]
    distortion_model: str
    d: tuple[float, ...]


@dataclass(frozen=True)
class BagFrame:
    """One synchronised frame: RGB uint8 (H, W, 3), depth float32 metres (H, W), pose 4x4."""

    stamp_ns: int
    rgb: npt.NDArray[np.uint8]
    depth_m: npt.NDArray[np.float32]
    T_world_camera: npt.NDArray[np.float64]


def _nearest(topic: str, candidates: list[str]) -> list[str]:
    """The candidates sharing the longest leading path with ``topic`` (at least its first part), e.g.
    ``/front/camera/color/image_raw`` for ``/front/camera/aligned_depth_to_color/image_raw``."""

    def shared(t: str) -> int:
        n = 0
        for a, b in zip(topic.strip("/").split("/"), t.strip("/").split("/"), strict=False):
            if a != b:
                break
            n += 1
        return n

    best = max((shared(t) for t in candidates), default=0)
    return [t for t in candidates if shared(t) == best] if best > 0 else []


def _choose_topics(
    reader: BagReader, depth: str | None, color: str | None, info: str | None, near: bool = False
) -> BagTopics:
    """The depth, colour and CameraInfo topics; ``near``: an unnamed colour or CameraInfo topic is
    looked for among those sharing the longest leading path with the depth topic (one camera of a rig)."""
    by_type: dict[str, list[str]] = {}
    for c in reader.connections:
        by_type.setdefault(c.msgtype, []).append(c.topic)
    images = by_type.get(IMAGE_TYPE, [])
    infos = by_type.get(CAMERA_INFO_TYPE, [])

    def pick(given: str | None, candidates: list[str], words: tuple[str, ...], what: str) -> str:
        if given is not None:
            if given not in candidates:
                raise RecordingError(
                    f"{what} topic {given!r} is not in the bag (candidates: {candidates or 'none'})"
                )
            return given
        hits = [t for t in candidates if any(w in t.lower() for w in words)]
        if len(hits) == 1:
            return hits[0]
        if len(candidates) == 1 and what == "camera_info":
            return candidates[0]
        raise RecordingError(
            f"cannot tell which topic is the {what} stream among {candidates or 'no topics'}; "
            f"name it with --{what.replace('_', '-')}-topic"
        )

    d = pick(depth, images, ("depth",), "depth")
    colour_candidates = [t for t in images if t != d and (color is not None or "depth" not in t.lower())]
    if near and color is None:
        colour_candidates = _nearest(d, colour_candidates)
    col = pick(color, colour_candidates, ("color", "colour", "rgb", "image"), "color")
    depth_ns = d.rsplit("/", 1)[0]
    i = info
    if i is None:
        same_ns = [t for t in infos if t.rsplit("/", 1)[0] == depth_ns]
        i = same_ns[0] if len(same_ns) == 1 else None
    if i is None and near:
        i = pick(None, _nearest(d, infos), ("depth",), "camera_info")
    i = pick(i, infos, ("depth",), "camera_info")
    return BagTopics(depth=d, color=col, camera_info=i)


@dataclass
class BagPlan:
    """What an import will do, worked out in a first pass over the small messages and stamps."""

    topics: BagTopics
    camera: CameraModel
    world_frame: str
    pairs: list[tuple[int, int]]  # (depth stamp, colour stamp)
    tf: TfBuffer
    depth_frames: int
    color_frames: int


def plan_import(
    bag: Path,
    depth_topic: str | None = None,
    color_topic: str | None = None,
    camera_info_topic: str | None = None,
    world_frame: str | None = None,
    sync_tolerance_s: float = 0.02,
    min_pair_ratio: float = 0.5,
    tf_tolerance_s: float = 0.1,
    beside_depth: bool = False,
) -> tuple[BagReader, BagPlan]:
    """Work out an import of one camera; ``beside_depth``: unnamed colour and CameraInfo topics are
    looked for beside the depth topic (one camera of a rig)."""
    reader = BagReader(bag)
    topics = _choose_topics(reader, depth_topic, color_topic, camera_info_topic, beside_depth)
    tf_topics = {c.topic for c in reader.connections if c.msgtype == TF_TYPE}
    tf = TfBuffer(tolerance_s=tf_tolerance_s)
    camera: CameraModel | None = None
    depth_stamps: list[int] = []
    color_stamps: list[int] = []
    for topic, _, msg in reader.messages({topics.depth, topics.color, topics.camera_info} | tf_topics):
        if topic in tf_topics:
            tf.add(msg, static=topic.endswith("tf_static"))
        elif topic == topics.camera_info and camera is None:
            camera = CameraModel(
                frame_id=str(msg.header.frame_id).lstrip("/"),
                width=int(msg.width),
                height=int(msg.height),
                k=tuple(float(v) for v in msg.k),
                distortion_model=str(msg.distortion_model),
                d=tuple(float(v) for v in msg.d),
            )
        elif topic == topics.depth:
            if str(msg.encoding) not in DEPTH_ENCODINGS:
                raise RecordingError(
                    f"depth topic {topic} has encoding {msg.encoding!r}; expected one of {', '.join(DEPTH_ENCODINGS)}"
                )
            depth_stamps.append(stamp_ns(msg))
        elif topic == topics.color:
            if str(msg.encoding) not in COLOR_ENCODINGS:
                raise RecordingError(
                    f"colour topic {topic} has encoding {msg.encoding!r}; expected one of {', '.join(COLOR_ENCODINGS)}"
                )
            color_stamps.append(stamp_ns(msg))
    if camera is None:
        raise RecordingError(f"no CameraInfo on {topics.camera_info}")
    if not depth_stamps or not color_stamps:
        raise RecordingError(f"no messages on {topics.depth if not depth_stamps else topics.color}")
    if not tf_topics or not tf.frames:
        raise RecordingError("missing TF: the bag has no /tf or /tf_static messages, so frames have no pose")
    world = world_frame or tf.root_of(camera.frame_id)
    if world == camera.frame_id:
        raise RecordingError(f"missing TF: camera frame {camera.frame_id!r} is not in the TF tree")

    color_sorted = sorted(color_stamps)
    tol_ns = int(sync_tolerance_s * 1e9)
    pairs: list[tuple[int, int]] = []
    worst = 0
    for ds in sorted(set(depth_stamps)):  # a repeated stamp is one frame
        i = bisect.bisect_left(color_sorted, ds)
        near = [color_sorted[j] for j in (i - 1, i) if 0 <= j < len(color_sorted)]
        best = min(near, key=lambda c: abs(c - ds))
        if abs(best - ds) <= tol_ns:
            pairs.append((ds, best))
        else:
            worst = max(worst, abs(best - ds))
    if len(pairs) < min_pair_ratio * len(depth_stamps):
        raise RecordingError(
            f"unsynchronised streams: only {len(pairs)} of {len(depth_stamps)} depth frames on {topics.depth} have "
            f"a colour frame on {topics.color} within {sync_tolerance_s * 1e3:.0f} ms (worst gap "
            f"{worst / 1e6:.0f} ms); raise --sync-tolerance or record synchronised streams"
        )
    # Check every pose now so a missing TF fails before anything is written.
    for ds, _ in pairs:
        tf.lookup(world, camera.frame_id, ds)
    plan = BagPlan(topics, camera, world, pairs, tf, len(depth_stamps), len(color_stamps))
    return reader, plan


def iter_frames(reader: BagReader, plan: BagPlan) -> Iterator[BagFrame]:
    """Decode the planned pairs in depth-stamp order (colour frames are buffered until matched)."""
    partner = dict(plan.pairs)
    uses: dict[int, int] = {}  # colour stamp -> depth frames still to pair with it
    for _, c in plan.pairs:
        uses[c] = uses.get(c, 0) + 1
    colors: dict[int, npt.NDArray[np.uint8]] = {}
    depths: dict[int, npt.NDArray[np.float32]] = {}
    order = [d for d, _ in plan.pairs]  # sorted by depth stamp
    head = 0
    t = plan.topics
    for topic, _, msg in reader.messages({t.depth, t.color}):
        s = stamp_ns(msg)
        if topic == t.color and s in uses:
            colors[s] = color_to_rgb(msg, topic)
        elif topic == t.depth and s in partner:
            depths[s] = depth_to_metres(msg, topic)
        # Yield strictly in depth-stamp order, so the TUM lists come out sorted.
        while head < len(order) and order[head] in depths and partner[order[head]] in colors:
            ds = order[head]
            head += 1
            depth = depths.pop(ds)
            cs = partner[ds]
            rgb = colors[cs]
            if rgb.shape[:2] != depth.shape:
                raise RecordingError(
                    f"colour {rgb.shape[1]}x{rgb.shape[0]} on {t.color} differs from depth "
                    f"{depth.shape[1]}x{depth.shape[0]} on {t.depth}; record depth aligned to colour "
                    "(realsense2_camera align_depth.enable:=true)"
                )
            yield BagFrame(ds, rgb, depth, plan.tf.lookup(plan.world_frame, plan.camera.frame_id, ds))
            uses[cs] -= 1
            if uses[cs] == 0:
                del colors[cs]


# --- writing -------------------------------------------------------------------------------------


def intrinsics_of(camera: CameraModel) -> Intrinsics:
    """Pinhole intrinsics of the bag's depth CameraInfo; depth PNGs are written in millimetres."""
    k = camera.k
    try:
        return Intrinsics(
            width=camera.width, height=camera.height, fx=k[0], fy=k[4], cx=k[2], cy=k[5], depth_scale=1000.0
        )
    except ValueError as exc:
        raise RecordingError(
            f"CameraInfo of frame {camera.frame_id!r} is not a valid pinhole camera: {exc}"
        ) from exc


def recording_frames(reader: BagReader, plan: BagPlan) -> Iterator[RecordingFrame]:
    """The bag as ``glareguard.recording`` frames (timestamps in seconds), e.g. for a replaying source."""
    for frame in iter_frames(reader, plan):
        yield RecordingFrame(
            timestamp=frame.stamp_ns / 1e9,
            rgb=frame.rgb,
            depth_m=frame.depth_m,
            T_world_camera=frame.T_world_camera,
        )


@dataclass(frozen=True)
class ImportSummary:
    out: Path
    frames: int
    depth_frames: int
    color_frames: int
    topics: BagTopics
    world_frame: str
    camera_frame: str


def import_bag(
    bag: Path,
    out: Path,
    *,
    depth_topic: str | None = None,
    color_topic: str | None = None,
    camera_info_topic: str | None = None,
    world_frame: str | None = None,
    sync_tolerance_s: float = 0.02,
    min_pair_ratio: float = 0.5,
    tf_tolerance_s: float = 0.1,
    on_frame: Callable[[int, int], None] | None = None,
) -> ImportSummary:
    """Convert ``bag`` to a TUM-layout recording in ``out``; problems raise ``RecordingError``.

    ``on_frame(done, total)`` is called after each written frame (for a progress bar).
    """
    reader, plan = plan_import(
        bag,
        depth_topic,
        color_topic,
        camera_info_topic,
        world_frame,
        sync_tolerance_s,
        min_pair_ratio,
        tf_tolerance_s,
    )
    total = len(plan.pairs)
    info = _info(bag, plan)

    def progress(i: int) -> None:
        if on_frame is not None:
            on_frame(i + 1, total)

    write_recording(
        Path(out), intrinsics_of(plan.camera), recording_frames(reader, plan), info=info, progress=progress
    )
    n = total
    return ImportSummary(
        Path(out),
        n,
        plan.depth_frames,
        plan.color_frames,
        plan.topics,
        plan.world_frame,
        plan.camera.frame_id,
    )


def _info(bag: Path, plan: BagPlan) -> dict[str, Any]:
    return {
        "source": str(Path(bag).resolve()),
        "topics": {
            "depth": plan.topics.depth,
            "color": plan.topics.color,
            "camera_info": plan.topics.camera_info,
        },
        "world_frame": plan.world_frame,
        "camera_frame": plan.camera.frame_id,
        "distortion_model": plan.camera.distortion_model,
        "distortion_coefficients": list(plan.camera.d),
    }


# --- a rig: one depth (+ colour, CameraInfo) topic set per camera -> a rig recording ---------------


@dataclass(frozen=True)
class CameraTopics:
    """One camera of a rig in a bag: its id and its depth topic; colour and CameraInfo topics, when not
    named, are the ones beside the depth topic (sharing the longest leading path with it)."""

    camera_id: str
    depth: str
    color: str | None = None
    camera_info: str | None = None


def parse_camera_spec(spec: str) -> CameraTopics:
    """``ID=DEPTH_TOPIC[,COLOR_TOPIC[,CAMERA_INFO_TOPIC]]`` (empty parts: found beside the depth topic)."""
    cid, sep, rest = spec.partition("=")
    parts = [p.strip() for p in rest.split(",")] if sep else []
    if not sep or not cid.strip() or not parts or not parts[0] or len(parts) > 3:
        raise RecordingError(
            f"camera {spec!r} must read ID=DEPTH_TOPIC[,COLOR_TOPIC[,CAMERA_INFO_TOPIC]], "
            "e.g. front=/front/aligned_depth_to_color/image_raw"
        )
    parts += [""] * (3 - len(parts))
    return CameraTopics(cid.strip(), parts[0], parts[1] or None, parts[2] or None)


@dataclass(frozen=True)
class RigImportSummary:
    out: Path
    cameras: dict[str, ImportSummary]  # per camera id, in rig order; each ``out`` is its folder


def import_rig(
    bag: Path,
    out: Path,
    cameras: list[CameraTopics],
    *,
    world_frame: str | None = None,
    sync_tolerance_s: float = 0.02,
    min_pair_ratio: float = 0.5,
    tf_tolerance_s: float = 0.1,
    on_frame: Callable[[int, int], None] | None = None,
) -> RigImportSummary:
    """Convert ``bag`` to a rig recording in ``out`` (``glareguard.recording.rig``: ``rig.yaml`` and one
    TUM-layout recording per camera, in the given order); problems raise ``RecordingError`` before
    anything is written (every camera is planned first) and leave nothing under ``out``.

    ``on_frame(done, total)`` counts the frames of all cameras together.
    """
    from glareguard.recording import RigCameraRecording, write_rig
    from glareguard.recording.rig import check_camera_ids

    check_camera_ids([c.camera_id for c in cameras], "import")
    seen: dict[str, str] = {}
    for c in cameras:
        if c.depth in seen:
            raise RecordingError(
                f"cameras {seen[c.depth]!r} and {c.camera_id!r} both name depth topic {c.depth!r}"
            )
        seen[c.depth] = c.camera_id
    plans: list[tuple[CameraTopics, BagReader, BagPlan]] = []
    for c in cameras:
        try:
            reader, plan = plan_import(
                bag,
                c.depth,
                c.color,
                c.camera_info,
                world_frame,
                sync_tolerance_s,
                min_pair_ratio,
                tf_tolerance_s,
                beside_depth=True,
            )
        except RecordingError as exc:
            raise RecordingError(f"camera {c.camera_id!r}: {exc}") from exc
        plans.append((c, reader, plan))
    worlds = {plan.world_frame for _, _, plan in plans}
    if len(worlds) > 1:
        raise RecordingError(
            f"the cameras' TF trees have different roots ({', '.join(sorted(worlds))}); name one with --world-frame"
        )
    total = sum(len(plan.pairs) for _, _, plan in plans)
    done = 0

    def counted(frames: Iterator[RecordingFrame]) -> Iterator[RecordingFrame]:
        nonlocal done
        for fr in frames:
            yield fr
            done += 1
            if on_frame is not None:
                on_frame(done, total)

    write_rig(
        Path(out),
        [
            RigCameraRecording(
                c.camera_id,
                intrinsics_of(plan.camera),
                counted(recording_frames(reader, plan)),
                info={**_info(bag, plan), "camera_id": c.camera_id},
            )
            for c, reader, plan in plans
        ],
        info={"source": str(Path(bag).resolve()), "world_frame": plans[0][2].world_frame},
    )
    return RigImportSummary(
        Path(out),
        {
            c.camera_id: ImportSummary(
                Path(out) / c.camera_id,
                len(plan.pairs),
                plan.depth_frames,
                plan.color_frames,
                plan.topics,
                plan.world_frame,
                plan.camera.frame_id,
            )
            for c, _, plan in plans
        },
    )
