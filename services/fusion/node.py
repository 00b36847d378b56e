"""The fusion service: pairs frames and reliability maps by sequence number, runs the costmap engine and
publishes a costmap per fused frame, the degraded ratio and the slow-down trigger.

Pairing (``services.fusion.pairing``): frames leave in sequence order. A frame whose map is here is
fused with it. A frame whose map never comes (the reliability service skipped it when behind, or the
map is later than ``join_wait_periods`` frame periods within ``[join_wait_min_s, join_wait_s]``) goes
to the ``overload`` policy:

- ``reuse`` (default): fuse it with the newest map that joined its own frame, if that frame is within
  ``reuse_max_age_s`` / ``reuse_max_translation_m`` / ``reuse_max_rotation_deg`` (``reuse.py``); else
  do not fuse it;
- ``drop``: do not fuse it (the costmap rate follows the rate the reliability service sustains);
- ``fuse``: fuse it with R = 1 (validity gating), published with ``gated: false``.

Every such frame is counted (``frames_without_reliability``, split by why, and by what was done:
``frames_reused_map`` / ``frames_not_fused`` / ``frames_ungated``). An ungated frame enters the
degraded-mode ratio as fully unreliable. Methods other than drm_rgf need no maps: they never wait.
Each costmap names the map that gated it (``reliability_seq``: its own frame's seq or a reused map's;
``reliability_offset_ms``: how far apart the two frames were captured), so a reused map is never
mistaken for the frame's own.

Fallback (declared): when no reliability map arrived for ``reliability_timeout_s`` while frames keep
arriving, each frame is fused at once with R = 1 on every pixel: in RGF that is the validity/range
gating baseline on the same map, so nothing already observed is lost. Such costmaps say
``fallback: true, gated: false, method: validity_gating``, the heartbeat state is ``fallback`` and the
slow-down trigger is active (``reliability_stale``). The first fresh map switches back.

The slow-down trigger follows ``slowdown.SlowdownPolicy``: fallback, then too many ungated costmaps in
the last ``gate_window_s``, then the engine's degraded mode.

Several cameras (docs/design.md section 5): frames and maps carry ``camera_id`` and each camera's
``seq`` counts on its own, so each camera has its own pairing, map reuse and intrinsics check, and a
frame pairs only with its own camera's map. Every camera's frames go into the one engine (one
costmap, ``CostmapEngine.add_camera``); the costmap names the camera whose frame it folded in last.
Frames released together from several cameras are fused in capture order. Fallback is judged over
all cameras' maps together.

A reliability service with ``frame_stride`` k > 1 computes one map per k frames of a camera and says
so on it (``covers_frames``); the pairing releases the frames in between at once (``covered``) and
each is gated by the covering map under the same reuse bounds, whatever ``overload`` says (counted as
``frames_covered``; its costmap says ``reused_map``). Out of the bounds (the robot turned fast) such a
frame goes to the ``overload`` policy like any frame without a map (``frames_covered_beyond_reuse``).

``pairing: lossless`` (replays) makes a frame wait for its map until fallback instead of a deadline.
The engine's kernels are compiled before the first heartbeat says ``ok`` (``warmup``).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from glareguard.bus.ring import Sample
from glareguard.bus.service import ServiceBase
from glareguard.bus.transport import Transport
from glareguard.camera import Intrinsics
from glareguard.errors import InputError
from glareguard.schemas import codec, keys
from glareguard.schemas.messages import (
    DEFAULT_CAMERA_ID,
    Costmap,
    ReliabilityMap,
    RgbdFrame,
    SlowdownTrigger,
)
from glareguard.services.fusion.node_settings import FusionServiceSettings
from glareguard.services.fusion.pairing import COUNTERS as PAIRING_COUNTERS
from glareguard.services.fusion.pairing import FramePairing, Reason
from glareguard.services.fusion.reuse import MapReuse
from glareguard.services.fusion.slowdown import SlowdownPolicy

F32 = npt.NDArray[np.float32]
FALLBACK_METHOD = "validity_gating"
# Why a frame was fused without its reliability map -> the counter that counts it.
WITHOUT_RELIABILITY: dict[Reason, str] = {
    "covered": "frames_covered_beyond_reuse",
    "skipped": "frames_reliability_skipped",
    "late": "frames_reliability_late",
    "fallback": "fallback_frames",
    "overflow": "frames_pending_overflow",
    "reset": "frames_stream_reset",
}


class Snapshot(Protocol):
    costs: npt.NDArray[np.uint8]
    origin_xy_m: tuple[float, float]
    resolution_m: float
    low_reliability_ratio: float
    smoothed_low_reliability_ratio: float
    degraded: bool


class Engine(Protocol):
    def update(
        self,
        depth_m: F32,
        T_world_camera: npt.NDArray[np.float64],
        reliability: F32 | None = None,
        robot_xy_m: tuple[float, float] | None = None,
        ungated: bool = False,
        camera_id: str | None = None,
    ) -> Any: ...

    def add_camera(self, camera_id: str, intrinsics: Intrinsics) -> None: ...


class EngineFactory(Protocol):
    """Builds the engine for the first camera seen (called without ``camera_id`` for the default one)."""

    def __call__(
        self, settings: FusionServiceSettings, intrinsics: Intrinsics, camera_id: str = ...
    ) -> Engine: ...


def default_engine(
    settings: FusionServiceSettings, intrinsics: Intrinsics, camera_id: str = DEFAULT_CAMERA_ID
) -> Engine:
    from glareguard.services.fusion.engine import CostmapEngine

    return CostmapEngine(
        settings.fusion, intrinsics, settings.method, backend=settings.backend, camera_id=camera_id
    )


@dataclass
class CameraStream:
    """One camera's side of fusion: its pairing by seq, its reused maps, its released poses."""

    pairing: FramePairing[tuple[RgbdFrame, int], ReliabilityMap]
    reuse: MapReuse[ReliabilityMap]
    # pose and stamp of recently released frames, so a map that comes after its frame still counts
    released_poses: dict[int, tuple[npt.NDArray[np.float64], int]] = field(default_factory=dict)
    intrinsics: Intrinsics | None = None


def occupancy_of(costs: npt.NDArray[np.uint8]) -> npt.NDArray[np.int8]:
    from glareguard.schemas.costcodes import costs_to_occupancy_grid

    return costs_to_occupancy_grid(costs)


def pose_xy_yaw(T_world_camera: npt.NDArray[np.float64]) -> tuple[float, float, float]:
    """Camera x, y and heading (the optical axis projected on the x-y plane, rad from +x to +y)."""
    return (
        float(T_world_camera[0, 3]),
        float(T_world_camera[1, 3]),
        float(np.arctan2(T_world_camera[1, 2], T_world_camera[0, 2])),
    )


def warm_up(factory: EngineFactory, settings: FusionServiceSettings) -> None:
    """Run one frame through a throw-away engine so numba compiles (or loads) every kernel now.

    The inputs have the dtypes and flags of decoded wire messages, so the live frames hit the same
    compiled specialisations.
    """
    k = Intrinsics(width=16, height=12, fx=10.0, fy=10.0, cx=8.0, cy=6.0)
    engine = factory(settings, k)
    depth = np.full((k.height, k.width), 1.5, np.float32)
    pose = np.array([[0, 0, 1, 0], [-1, 0, 0, 0], [0, -1, 0, 0.3], [0, 0, 0, 1]], np.float64)
    pose.flags.writeable = False
    rel = np.full(depth.shape, 0.9, np.float32)
    # an unreliable run between reliable edges on the centre row (world z 0.3 m, in the band): pane
    # completion, when on, fills it, so its fill kernel is compiled here and not at the first pane
    rel[6, 4:11] = 0.1
    engine.update(depth, pose, rel if settings.method == "drm_rgf" else None)
    if settings.method == "drm_rgf":
        engine.update(depth, pose, None, ungated=True)


class FusionNode:
    def __init__(
        self,
        settings: FusionServiceSettings,
        transport: Transport,
        engine_factory: EngineFactory = default_engine,
    ) -> None:
        self.settings = settings
        rid = settings.robot_id
        self.base = ServiceBase(
            transport, rid, "fusion", settings.heartbeat_period_s, settings.max_message_bytes
        )
        self._factory = engine_factory
        if settings.warmup:
            t0 = time.perf_counter()
            warm_up(engine_factory, settings)
            self.base.log.info("fusion kernels ready in %.1f s", time.perf_counter() - t0)
        self.engine: Engine | None = None
        self.intrinsics: Intrinsics | None = None  # the first camera's
        self._primary_cam: str | None = None
        self._added: set[str] = set()
        self.streams: dict[str, CameraStream] = {}
        self._frames = transport.subscribe(keys.rgbd(rid), capacity=settings.max_pending)
        self._maps = transport.subscribe(keys.reliability(rid), capacity=settings.max_pending)
        self._costmap_pub = transport.publisher(keys.costmap(rid))
        self._slow_pub = transport.publisher(keys.slowdown(rid))
        self._latest_costmap: bytes | None = None
        self._latest_slowdown: bytes | None = None
        self._lock = threading.Lock()
        transport.queryable(keys.costmap(rid), self._answer_costmap)
        transport.queryable(keys.slowdown(rid), self._answer_slowdown)
        from glareguard.services.fusion.engine import METHOD_TABLE

        self.needs_maps = METHOD_TABLE[settings.method].uses_reliability
        self.policy = SlowdownPolicy(settings.gate_window_s, settings.max_ungated_share)
        # start-up grace: until the first map, the timeout runs from the first frame, not from our start
        self._last_map_mono: float | None = None
        self._first_frame_mono: float | None = None
        self._last_frame_mono: float | None = None
        self.fallback = False
        self._slow_state: tuple[bool, str] | None = None
        self._next_slow = 0.0
        self._last_ratio = 0.0
        self._degraded = False
        self._last_seq = 0
        for name in (
            "frames_in",
            "maps_in",
            "costmaps_out",
            "frames_without_reliability",
            "frames_reused_map",
            "frames_covered",
            "frames_not_fused",
            "frames_ungated",
            *WITHOUT_RELIABILITY.values(),
            *PAIRING_COUNTERS,
        ):
            self.base.counters[name] = 0
        self.base.counters["fallback_entered"] = 0
        self.base.mode = settings.method
        self.base.state = "ok"
        self.base.heartbeat(force=True)

    # ---- cameras ---------------------------------------------------------------------------------
    def _stream(self, camera_id: str) -> CameraStream:
        stream = self.streams.get(camera_id)
        if stream is None:
            st = self.settings
            if st.pairing == "lossless":
                wait = st.reliability_timeout_s
                pairing: FramePairing[tuple[RgbdFrame, int], ReliabilityMap] = FramePairing(
                    wait, 1.0, st.max_pending, wait
                )
            else:
                pairing = FramePairing(
                    st.join_wait_s,
                    st.join_wait_periods,
                    st.max_pending,
                    st.join_wait_min_s,
                    latency_factor=st.join_wait_latency_factor,
                )
            reuse: MapReuse[ReliabilityMap] = MapReuse(
                st.reuse_max_age_s, st.reuse_max_translation_m, st.reuse_max_rotation_deg
            )
            stream = self.streams[camera_id] = CameraStream(pairing, reuse)
        return stream

    @property
    def pairing(self) -> FramePairing[tuple[RgbdFrame, int], ReliabilityMap]:
        """The first camera's pairing (the default camera's before any frame)."""
        first = next(iter(self.streams), DEFAULT_CAMERA_ID)
        return self._stream(first).pairing

    def _pending(self) -> int:
        return sum(s.pairing.pending for s in self.streams.values())

    # ---- queryables ------------------------------------------------------------------------------
    def _answer_costmap(self, selector: str) -> list[tuple[str, bytes]]:
        with self._lock:
            latest = self._latest_costmap
        return [] if latest is None else [(keys.costmap(self.settings.robot_id), latest)]

    def _answer_slowdown(self, selector: str) -> list[tuple[str, bytes]]:
        with self._lock:
            latest = self._latest_slowdown
        return [] if latest is None else [(keys.slowdown(self.settings.robot_id), latest)]

    # ---- ingestion -------------------------------------------------------------------------------
    def _take_frames(self, samples: list[Sample]) -> None:
        for sample in samples:
            self.base.count("frames_in")
            frame = self.base.decode(sample, RgbdFrame)
            if frame is None:
                continue
            k = frame.intrinsics()
            stream = self._stream(frame.camera_id)
            if stream.intrinsics is not None and k != stream.intrinsics:
                self.base.count("bad_messages")
                self.base.log.warning(
                    "dropped frame seq %d of camera %s: intrinsics changed mid-stream",
                    frame.header.seq,
                    frame.camera_id,
                )
                continue
            stream.intrinsics = k
            now = time.monotonic()
            self._last_frame_mono = now
            if self._first_frame_mono is None:
                self._first_frame_mono = now
            # arrival on the monotonic clock, from the sample's wall-clock arrival (it may have waited)
            arrived = now - max(0.0, (time.time_ns() - sample.received_ns) / 1e9)
            stream.pairing.add_frame(
                frame.header.seq, (frame, sample.received_ns), arrived, frame.header.stamp_ns
            )

    def _take_maps(self, samples: list[Sample]) -> None:
        for sample in samples:
            self.base.count("maps_in")
            rm = self.base.decode(sample, ReliabilityMap)
            if rm is None:
                continue
            self._last_map_mono = time.monotonic()
            stream = self._stream(rm.camera_id)
            released = stream.released_poses.get(rm.header.seq)
            if released is not None:  # its frame already went: the map can still serve the next ones
                stream.reuse.keep(rm, *released)
            stream.pairing.add_map(rm.header.seq, rm, rm.covers_frames)

    # ---- the loop --------------------------------------------------------------------------------
    def step(self, timeout_s: float = 0.05) -> int:
        """Wait up to ``timeout_s`` for input, fuse what is ready; the number of costmaps published."""
        if not self.needs_maps:
            self._maps.drain()  # a method without reliability maps never waits for one
        if self.fallback or not self.needs_maps or not self._pending():
            first = self._frames.recv(timeout_s)
            self._take_frames(([first] if first else []) + self._frames.drain())
            self._take_maps(self._maps.drain())
        else:  # a frame waits for its map: wake for the map or at the frame's deadline
            now = time.monotonic()
            deadlines = [d for s in self.streams.values() if (d := s.pairing.next_deadline(now)) is not None]
            until = min(deadlines) if deadlines else None
            first = self._maps.recv(timeout_s if until is None else min(timeout_s, until))
            self._take_maps(([first] if first else []) + self._maps.drain())
            self._take_frames(self._frames.drain())
        now = time.monotonic()
        published = 0
        timeout = self.settings.reliability_timeout_s
        # stale only while frames flow: with no frames at all there is nothing to fall back for
        frames_flowing = self._last_frame_mono is not None and now - self._last_frame_mono <= timeout
        since = self._last_map_mono if self._last_map_mono is not None else self._first_frame_mono
        stale = self.needs_maps and since is not None and now - since > timeout and frames_flowing
        if stale and not self.fallback:
            self._enter_fallback(now)
        elif self.fallback and not stale:
            self._leave_fallback()
        # every frame leaves its camera's pairing once, in seq order, with its map or without one
        wait = self.needs_maps and not self.fallback
        released = [(cam, r) for cam, s in self.streams.items() for r in s.pairing.release(now, wait)]
        if len(self.streams) > 1:  # several cameras: fuse in capture order (sort is stable per camera)
            released.sort(key=lambda cr: cr[1].frame[0].header.stamp_ns)
        for _cam, r in released:
            frame, received_ns = r.frame
            published += self._route(frame, r.map, r.arrived, received_ns, r.reason)
        for name in PAIRING_COUNTERS:
            self.base.counters[name] = sum(s.pairing.counters[name] for s in self.streams.values())
        self._publish_slowdown(now)
        # samples the newest-wins buffers overwrote before this loop read them (fusion behind)
        self.base.counters["frames_overwritten"] = self._frames.overwritten
        self.base.counters["maps_overwritten"] = self._maps.overwritten
        self.base.heartbeat()
        return published

    def _enter_fallback(self, now: float) -> None:
        self.fallback = True
        self.base.count("fallback_entered")
        self.base.state = "fallback"
        self.base.mode = f"fallback:{FALLBACK_METHOD}"
        self.base.detail = (
            f"no reliability map for {now - (self._last_map_mono or self._first_frame_mono or now):.1f} s (timeout "
            f"{self.settings.reliability_timeout_s:.1f} s): validity gating + slow-down"
        )
        self.base.log.warning("reliability maps stale: %s", self.base.detail)
        self.base.heartbeat(force=True)

    def _leave_fallback(self) -> None:
        self.fallback = False
        self.base.state = "ok"
        self.base.mode = self.settings.method
        self.base.detail = ""
        self.base.log.warning("reliability maps are back: %s", self.settings.method)
        self.base.heartbeat(force=True)

    def _route(
        self,
        frame: RgbdFrame,
        rm: ReliabilityMap | None,
        arrived: float,
        received_ns: int,
        reason: Reason = "joined",
    ) -> int:
        """Decide how a released frame is fused (with its map, a reused one, ungated, or not at all)."""
        if not self.needs_maps:
            return self._fuse(frame, None, arrived, received_ns, gated=True)
        stream = self._stream(frame.camera_id)
        poses = stream.released_poses
        poses[frame.header.seq] = (frame.T_world_camera, frame.header.stamp_ns)
        while len(poses) > 4 * self.settings.max_pending:
            del poses[next(iter(poses))]  # released in seq order: the oldest
        if rm is not None:
            stream.reuse.keep(rm, frame.T_world_camera, frame.header.stamp_ns)
            return self._fuse(frame, rm, arrived, received_ns, gated=True)
        if reason == "covered":
            # by design, not overload: the covering map gates it whatever ``overload`` says
            fused = self._fuse_reused(stream, frame, arrived, received_ns, "frames_covered")
            if fused is not None:
                return fused
        self.base.count("frames_without_reliability")
        self.base.count(WITHOUT_RELIABILITY.get(reason, "fallback_frames"))
        if reason == "reset":
            stream.reuse.reset()
            poses.clear()
        if reason == "fallback" or self.settings.overload == "fuse":
            return self._fuse(frame, None, arrived, received_ns, gated=False)
        if self.settings.overload == "reuse":
            fused = self._fuse_reused(stream, frame, arrived, received_ns, "frames_reused_map")
            if fused is not None:
                return fused
        self.base.count("frames_not_fused")
        return 0

    def _fuse_reused(
        self, stream: CameraStream, frame: RgbdFrame, arrived: float, received_ns: int, counter: str
    ) -> int | None:
        """Fuse with the newest map within the reuse bounds, counted in ``counter``; None: none is."""
        kept = stream.reuse.find(frame.T_world_camera, frame.header.stamp_ns)
        if kept is None:
            return None
        self.base.count(counter)
        return self._fuse(frame, kept, arrived, received_ns, gated=True, reused=True)

    def _fuse(
        self,
        frame: RgbdFrame,
        rm: ReliabilityMap | None,
        arrived: float,
        received_ns: int,
        gated: bool,
        reused: bool = False,
    ) -> int:
        seq = frame.header.seq
        cam = frame.camera_id
        if self.engine is None:
            self.intrinsics = frame.intrinsics()
            self._primary_cam = cam
            if cam == DEFAULT_CAMERA_ID:
                self.engine = self._factory(self.settings, self.intrinsics)
            else:
                self.engine = self._factory(self.settings, self.intrinsics, camera_id=cam)
        elif cam != self._primary_cam and cam not in self._added:
            try:
                self.engine.add_camera(cam, frame.intrinsics())
            except InputError as exc:
                self.base.count("bad_messages")
                self.base.log.warning("dropped frame seq %d of camera %s: %s", seq, cam, exc)
                return 0
            self._added.add(cam)
        t0 = time.perf_counter()
        depth = frame.depth_m()
        reliability = None if rm is None else rm.to_float()
        ungated = self.needs_maps and not gated
        try:
            if cam == self._primary_cam:  # one camera: the call it always was
                snap = self.engine.update(depth, frame.T_world_camera, reliability, ungated=ungated)
            else:
                snap = self.engine.update(
                    depth, frame.T_world_camera, reliability, ungated=ungated, camera_id=cam
                )
        except InputError as exc:
            self.base.count("bad_messages")
            self.base.log.warning("dropped frame seq %d: %s", seq, exc)
            return 0
        update_ms = (time.perf_counter() - t0) * 1e3
        if not gated:
            self.base.count("frames_ungated")
        if rm is None or reused:
            timings = dict(frame.header.timings_ms)
        else:
            timings = {**frame.header.timings_ms, **rm.header.timings_ms}
        timings["fusion.transport"] = max(0.0, (received_ns - frame.header.stamp_ns) / 1e6)
        timings["fusion.join_wait"] = max(0.0, (time.monotonic() - arrived) * 1e3 - update_ms)
        timings["fusion.update"] = update_ms
        self._last_ratio = float(np.clip(snap.smoothed_low_reliability_ratio, 0.0, 1.0))
        self._degraded = bool(snap.degraded)
        cm = Costmap(
            header=frame.header.model_copy(update={"timings_ms": timings}),
            camera_id=cam,
            resolution_m=float(snap.resolution_m),
            origin_xy_m=(float(snap.origin_xy_m[0]), float(snap.origin_xy_m[1])),
            occupancy=occupancy_of(snap.costs),
            costs=snap.costs,
            method=self.settings.method if gated else FALLBACK_METHOD,
            gated=gated,
            reliability_seq=None if rm is None else rm.header.seq,
            reliability_offset_ms=self._offset_ms(frame, rm, reused),
            robot_pose=pose_xy_yaw(frame.T_world_camera),
            # the mode: maps stale for reliability_timeout_s (one frame without its map is not it)
            fallback=not gated and self.fallback,
            low_reliability_ratio=float(np.clip(snap.low_reliability_ratio, 0.0, 1.0)),
            degraded=bool(snap.degraded),
        )
        payload = codec.encode(cm, self.settings.max_message_bytes)
        with self._lock:
            self._latest_costmap = payload
        self._costmap_pub.put(payload)
        self.policy.record(time.monotonic(), gated)
        self.base.count("costmaps_out")
        self._last_seq = seq
        return 1

    @staticmethod
    def _offset_ms(frame: RgbdFrame, rm: ReliabilityMap | None, reused: bool) -> float | None:
        """Capture-time distance to the frame of the map that gated ``frame``; a map's header stamp is
        its frame's capture time (the wire contract), and its own map is that of the same frame."""
        if rm is None:
            return None
        return abs(frame.header.stamp_ns - rm.header.stamp_ns) / 1e6 if reused else 0.0

    def _publish_slowdown(self, now: float) -> None:
        decision = self.policy.decide(now, self.fallback, self._degraded)
        state = (decision.active, decision.reason)
        if state == self._slow_state and now < self._next_slow:
            return
        if state != self._slow_state:
            self.base.log.info(
                "slow-down %s (%s, ungated share %.2f)",
                "on" if decision.active else "off",
                decision.reason,
                decision.ungated_share,
            )
        self._slow_state = state
        self._next_slow = now + self.settings.slowdown_period_s
        d = self.settings.fusion.degraded
        trig = SlowdownTrigger(
            header=self.base.header(self._last_seq, time.time_ns()),
            active=decision.active,
            reason=decision.reason,
            ratio=self._last_ratio,
            on_threshold=d.on_ratio,
            off_threshold=d.off_ratio,
            ungated_share=decision.ungated_share,
        )
        payload = codec.encode(trig)
        with self._lock:
            self._latest_slowdown = payload
        self._slow_pub.put(payload)


def build(settings: FusionServiceSettings, transport: Transport) -> FusionNode:
    """The service runtime's entry (``glareguard.launch.registry``)."""
    return FusionNode(settings, transport)
