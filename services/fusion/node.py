"""The fusion service: joins frames and reliability maps by sequence number, runs the RGF costmap
engine and publishes the costmap after every fused frame, the degraded ratio and the slow-down trigger.

Joining: a frame waits at most ``join_wait_s`` for the map with its ``seq``; frames the reliability
service skipped (it serves the newest) are dropped and counted once a later pair is fused.

Fallback (declared): when no reliability map arrived for ``reliability_timeout_s`` while frames keep
arriving, the node fuses each
frame immediately with R = 1 on every pixel. In RGF that passes every valid, in-range measurement at
full weight through the same projection, grid and hysteresis: exactly the validity/range gating
baseline, applied to the same map so nothing already observed is lost. While in fallback the costmap
says ``fallback: true, method: validity_gating``, the heartbeat state is ``fallback`` and the slow-down
trigger is active with reason ``reliability_stale``. The first fresh map switches back.
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from typing import Any, Literal, Protocol

import numpy as np
import numpy.typing as npt

from glareguard.bus.ring import Sample
from glareguard.bus.service import ServiceBase
from glareguard.bus.transport import Transport
from glareguard.camera import Intrinsics
from glareguard.errors import InputError
from schemas import codec, keys
from schemas.messages import Costmap, ReliabilityMap, RgbdFrame, SlowdownTrigger
from services.fusion.node_settings import FusionServiceSettings

F32 = npt.NDArray[np.float32]
FALLBACK_METHOD = "validity_gating"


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
    ) -> Any: ...


EngineFactory = Callable[[FusionServiceSettings, Intrinsics], Engine]


def default_engine(settings: FusionServiceSettings, intrinsics: Intrinsics) -> Engine:
    from services.fusion.engine import CostmapEngine

    return CostmapEngine(settings.fusion, intrinsics, settings.method, backend=settings.backend)  # type: ignore[arg-type]


def occupancy_of(costs: npt.NDArray[np.uint8]) -> npt.NDArray[np.int8]:
    from services.fusion.costcodes import costs_to_occupancy_grid

    return costs_to_occupancy_grid(costs)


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
        self.engine: Engine | None = None
        self.intrinsics: Intrinsics | None = None
        self._frames = transport.subscribe(keys.rgbd(rid), capacity=settings.max_pending)
        self._maps = transport.subscribe(keys.reliability(rid), capacity=settings.max_pending)
        self._costmap_pub = transport.publisher(keys.costmap(rid))
        self._slow_pub = transport.publisher(keys.slowdown(rid))
        self._latest_costmap: bytes | None = None
        self._latest_slowdown: bytes | None = None
        self._lock = threading.Lock()
        transport.queryable(keys.costmap(rid), self._answer_costmap)
        transport.queryable(keys.slowdown(rid), self._answer_slowdown)
        self._pending_frames: OrderedDict[int, tuple[RgbdFrame, float, int]] = OrderedDict()
        self._pending_maps: OrderedDict[int, ReliabilityMap] = OrderedDict()
        self._last_map_mono = time.monotonic()  # startup grace: one timeout before falling back
        self._last_frame_mono: float | None = None
        self.fallback = False
        self._slow_state: tuple[bool, str] | None = None
        self._next_slow = 0.0
        self._ones: F32 | None = None
        self._last_ratio = 0.0
        self._degraded = False
        self._last_seq = 0
        for name in (
            "frames_in",
            "maps_in",
            "costmaps_out",
            "frames_unjoined",
            "maps_unjoined",
            "fallback_frames",
        ):
            self.base.counters[name] = 0
        self.base.counters["fallback_entered"] = 0
        self.base.mode = settings.method
        self.base.state = "ok"
        self.base.heartbeat(force=True)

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
            if self.intrinsics is not None and k != self.intrinsics:
                self.base.count("bad_messages")
                self.base.log.warning("dropped frame seq %d: intrinsics changed mid-stream", frame.header.seq)
                continue
            self._last_frame_mono = time.monotonic()
            self._pending_frames[frame.header.seq] = (frame, self._last_frame_mono, sample.received_ns)
            while len(self._pending_frames) > self.settings.max_pending:
                self._pending_frames.popitem(last=False)
                self.base.count("frames_unjoined")

    def _take_maps(self, samples: list[Sample]) -> None:
        for sample in samples:
            self.base.count("maps_in")
            rm = self.base.decode(sample, ReliabilityMap)
            if rm is None:
                continue
            self._last_map_mono = time.monotonic()
            self._pending_maps[rm.header.seq] = rm
            while len(self._pending_maps) > self.settings.max_pending:
                self._pending_maps.popitem(last=False)
                self.base.count("maps_unjoined")

    # ---- the loop --------------------------------------------------------------------------------
    def step(self, timeout_s: float = 0.05) -> int:
        """Wait up to ``timeout_s`` for input, fuse what is ready; the number of costmaps published."""
        wait_on = self._frames if (self.fallback or not self._pending_frames) else self._maps
        first = wait_on.recv(timeout_s)
        if wait_on is self._frames:
            self._take_frames(([first] if first else []) + self._frames.drain())
            self._take_maps(self._maps.drain())
        else:
            self._take_maps(([first] if first else []) + self._maps.drain())
            self._take_frames(self._frames.drain())
        now = time.monotonic()
        published = 0
        timeout = self.settings.reliability_timeout_s
        # stale only while frames flow: with no frames at all there is nothing to fall back for
        frames_flowing = self._last_frame_mono is not None and now - self._last_frame_mono <= timeout
        stale = now - self._last_map_mono > timeout and frames_flowing
        if stale and not self.fallback:
            self._enter_fallback(now)
        elif self.fallback and not stale:
            self._leave_fallback()
        # joined pairs, oldest first; frames older than a joined one were skipped upstream
        for seq in sorted(set(self._pending_frames) & set(self._pending_maps)):
            for older in [s for s in self._pending_frames if s < seq]:
                del self._pending_frames[older]
                self.base.count("frames_unjoined")
            frame, arrived, received_ns = self._pending_frames.pop(seq)
            rm = self._pending_maps.pop(seq)
            published += self._fuse(frame, rm, arrived, received_ns)
        for seq in [s for s in self._pending_maps if self._pending_frames and s < min(self._pending_frames)]:
            del self._pending_maps[seq]
            self.base.count("maps_unjoined")
        # frames that waited too long
        for seq, (frame, arrived, received_ns) in list(self._pending_frames.items()):
            if self.fallback:
                del self._pending_frames[seq]
                published += self._fuse(frame, None, arrived, received_ns)
            elif now - arrived > self.settings.join_wait_s:
                del self._pending_frames[seq]
                self.base.count("frames_unjoined")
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
            f"no reliability map for {now - self._last_map_mono:.1f} s (timeout "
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

    def _fuse(self, frame: RgbdFrame, rm: ReliabilityMap | None, arrived: float, received_ns: int) -> int:
        seq = frame.header.seq
        if self.engine is None:
            self.intrinsics = frame.intrinsics()
            self.engine = self._factory(self.settings, self.intrinsics)
        t0 = time.perf_counter()
        depth = frame.depth_m()
        if rm is None:
            if self._ones is None or self._ones.shape != depth.shape:
                self._ones = np.ones(depth.shape, np.float32)
            reliability = self._ones
        else:
            reliability = rm.to_float()
        try:
            snap = self.engine.update(depth, frame.T_world_camera, reliability)
        except InputError as exc:
            self.base.count("bad_messages")
            self.base.log.warning("dropped frame seq %d: %s", seq, exc)
            return 0
        update_ms = (time.perf_counter() - t0) * 1e3
        if rm is None:
            self.base.count("fallback_frames")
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
            resolution_m=float(snap.resolution_m),
            origin_xy_m=(float(snap.origin_xy_m[0]), float(snap.origin_xy_m[1])),
            occupancy=occupancy_of(snap.costs),
            costs=snap.costs,
            method=FALLBACK_METHOD if rm is None else self.settings.method,
            fallback=rm is None,
            low_reliability_ratio=float(np.clip(snap.low_reliability_ratio, 0.0, 1.0)),
            degraded=bool(snap.degraded),
        )
        payload = codec.encode(cm, self.settings.max_message_bytes)
        with self._lock:
            self._latest_costmap = payload
        self._costmap_pub.put(payload)
        self.base.count("costmaps_out")
        self._last_seq = seq
        return 1

    def _publish_slowdown(self, now: float) -> None:
        state: tuple[bool, Literal["clear", "low_reliability", "reliability_stale"]]
        if self.fallback:
            state = (True, "reliability_stale")
        elif self._degraded:
            state = (True, "low_reliability")
        else:
            state = (False, "clear")
        if state == self._slow_state and now < self._next_slow:
            return
        if state != self._slow_state:
            self.base.log.info("slow-down %s (%s)", "on" if state[0] else "off", state[1])
        self._slow_state = state
        self._next_slow = now + self.settings.slowdown_period_s
        d = self.settings.fusion.degraded
        trig = SlowdownTrigger(
            header=self.base.header(self._last_seq, time.time_ns()),
            active=state[0],
            reason=state[1],
            ratio=self._last_ratio,
            on_threshold=d.on_ratio,
            off_threshold=d.off_ratio,
        )
        payload = codec.encode(trig)
        with self._lock:
            self._latest_slowdown = payload
        self._slow_pub.put(payload)

    def run(self, stop: threading.Event) -> None:
        while not stop.is_set():
            self.step(0.05)
        self.base.stopping()
