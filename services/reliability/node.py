"""The reliability service: RGB-D frames in, quantised DRM-Net reliability maps out.

The frame subscription holds ``frame_buffer`` samples, one by default (newest wins): when inference
falls behind the source, the service always serves the newest frame and counts the ones it skipped (by
sequence gaps), so it never works through a queue of stale frames. A replay in lossless flow sets it to
its flow window, so every frame is served in order.

With ``frame_stride`` k > 1 the service computes a map for a camera's frame only when it is at least k
frames after that camera's last computed one, and says so on the map (``covers_frames`` = k): the
frames in between get no map of their own, and fusion, told not to wait for them, gates them with this
one within its reuse bounds. Skipping is a promise kept by construction: the next computed seq is at
least seq + k, k being what the last map said (a stride that changes applies from the next map on).
Covered frames still update the previous depth, so the temporal input stays |D_t - D_t-1| of
consecutive frames, as in training. ``frame_stride: auto`` picks k after every map from the measured
map time and the frame rate (``stride.StrideController``); the heartbeat's ``frame_stride`` counter
says which k the last map announced.
"""

from __future__ import annotations

import time
from typing import Literal, Protocol

import numpy as np
import numpy.typing as npt

from glareguard.bus.service import ServiceBase
from glareguard.bus.transport import Transport
from glareguard.errors import InputError
from glareguard.schemas import codec, keys
from glareguard.schemas.messages import ReliabilityMap, RgbdFrame
from glareguard.services.reliability.node_settings import ReliabilityServiceSettings
from glareguard.services.reliability.stride import StrideController

F32 = npt.NDArray[np.float32]
WireDepth = npt.NDArray[np.uint16] | npt.NDArray[np.float32]


class Estimator(Protocol):
    """What the node needs of ``ReliabilityEstimator``."""

    @property
    def model_id(self) -> str: ...
    @property
    def tau_r(self) -> float: ...
    @property
    def model_sha256(self) -> str: ...
    def setup(self) -> None: ...
    def predict_wire(
        self,
        rgb: npt.NDArray[np.uint8] | None,
        depth: WireDepth,
        depth_scale: float,
        prev: WireDepth | None = None,
        bits: Literal[8, 16] = 8,
    ) -> npt.NDArray[np.uint8] | npt.NDArray[np.uint16]: ...


def warm_up(estimator: Estimator, height: int = 480, width: int = 848) -> None:
    """Predictions on a blank frame (with and without a previous depth, uint16 and float32 depth), so
    ONNX Runtime plans its graph and numba compiles the kernels before the first live frame. The arrays
    are read-only, as ones decoded from the wire are (numba compiles read-only arrays separately)."""
    rgb = np.zeros((height, width, 3), np.uint8)
    units = np.full((height, width), 1500, np.uint16)
    metres = np.full((height, width), 1.5, np.float32)
    for arr in (rgb, units, metres):
        arr.flags.writeable = False
    for depth in (units, metres):
        estimator.predict_wire(rgb, depth, 1000.0, None)
        estimator.predict_wire(rgb, depth, 1000.0, depth.copy())


class ReliabilityNode:
    def __init__(
        self, settings: ReliabilityServiceSettings, transport: Transport, estimator: Estimator
    ) -> None:
        self.settings = settings
        rid = settings.robot_id
        self.base = ServiceBase(
            transport, rid, "reliability", settings.heartbeat_period_s, settings.max_message_bytes
        )
        self.estimator = estimator
        estimator.setup()
        if settings.warmup:
            t0 = time.perf_counter()
            warm_up(estimator)
            self.base.log.info("reliability model ready in %.1f s", time.perf_counter() - t0)
        self.base.mode = estimator.model_id
        # /health shows which model file runs on which host: the id alone survives a retrain
        self.base.detail = f"model {estimator.model_id} sha256 {estimator.model_sha256}"
        self._frames = transport.subscribe(keys.rgbd(rid), capacity=settings.frame_buffer)
        self._pub = transport.publisher(keys.reliability(rid))
        # per camera of the rig: each camera's seq counts on its own and its temporal term is its own
        self._prev_depth: dict[str, WireDepth] = {}
        self._last_seq: dict[str, int] = {}
        # per camera, the first seq its last map did not cover: the promise that map made
        self._next_map_seq: dict[str, int] = {}
        st = settings.frame_stride
        self._auto = (
            StrideController(settings.max_frame_stride, settings.stride_budget_cores)
            if st == "auto"
            else None
        )
        for name in ("frames_in", "frames_served", "frames_skipped", "frames_covered"):
            self.base.counters[name] = 0
        self.base.counters["frame_stride"] = 1 if st == "auto" else st
        self.base.state = "ok"
        self.base.heartbeat(force=True)

    def step(self, timeout_s: float = 0.1) -> bool:
        """Serve the newest frame if one arrives within ``timeout_s``; True when a map was published."""
        sample = self._frames.recv(timeout_s)
        self.base.heartbeat()
        if sample is None:
            return False
        self.base.count("frames_in")
        frame = self.base.decode(sample, RgbdFrame)
        if frame is None:
            return False
        seq = frame.header.seq
        cam = frame.camera_id
        last = self._last_seq.get(cam)
        if last is not None and seq > last + 1:
            self.base.count("frames_skipped", seq - last - 1)
        elif last is not None and seq <= last:
            self._prev_depth.pop(cam, None)  # the source restarted or looped: no temporal term across it
            self._next_map_seq.pop(cam, None)
        self._last_seq[cam] = seq
        if self._auto is not None:
            self._auto.observe_frame(cam, seq, frame.header.stamp_ns)
        depth = frame.depth  # as the wire carries it: the estimator reads uint16 units directly
        if seq < self._next_map_seq.get(cam, seq):
            self._prev_depth[cam] = depth
            self.base.count("frames_covered")
            return False
        t0 = time.perf_counter()
        prev = self._prev_depth.get(cam) if self.settings.use_temporal else None
        if prev is not None and (prev.shape != depth.shape or prev.dtype != depth.dtype):
            prev = None
        try:
            q = self.estimator.predict_wire(frame.rgb, depth, frame.depth_scale, prev, self.settings.bits)
        except InputError as exc:
            self.base.count("bad_messages")
            self.base.log.warning("dropped frame seq %d: %s", seq, exc)
            return False
        infer_ms = (time.perf_counter() - t0) * 1e3
        self._prev_depth[cam] = depth
        fixed = self.settings.frame_stride
        stride = self._auto.observe_map(infer_ms / 1e3) if self._auto is not None else int(fixed)
        self._next_map_seq[cam] = seq + stride
        self.base.counters["frame_stride"] = stride
        queue_ms = max(0.0, (sample.received_ns - frame.header.stamp_ns) / 1e6)
        header = frame.header.with_timings(reliability__transport=queue_ms, reliability__infer=infer_ms)
        msg = ReliabilityMap(
            header=header,
            camera_id=cam,
            reliability=q,
            model_id=self.estimator.model_id,
            tau_r=self.estimator.tau_r,
            skipped_frames=self.base.counters["frames_skipped"],
            covers_frames=stride,
        )
        self._pub.put(codec.encode(msg, self.settings.max_message_bytes))
        self.base.count("frames_served")
        return True


def build(settings: ReliabilityServiceSettings, transport: Transport) -> ReliabilityNode:
    """The service runtime's entry: load the model (``ModelError`` names the file) and the node."""
    from glareguard.services.reliability.estimator import ReliabilityEstimator

    est = ReliabilityEstimator(
        settings.resolved_model_path(), settings.inference_threads(), settings.providers
    )
    return ReliabilityNode(settings, transport, est)
