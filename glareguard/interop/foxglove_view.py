"""Foxglove live view and MCAP recording of glareguard's state (needs the ``ros`` extra).

Topics (all in one ``foxglove.Context``, so the WebSocket server and an MCAP file see the same):

- ``/glareguard/costmap``      foxglove.Grid, one uint8 field ``cost`` (Nav2 codes), row = y, cell (0, 0)
                               at the grid pose; Foxglove's 3D panel colours it with a colour map.
- ``/glareguard/reliability``  foxglove.RawImage ``32FC1``, R in [0, 1] per pixel (exact values survive
                               MCAP replay; the Image panel shows it with a value range of 0..1).
- ``/glareguard/rgb``          foxglove.RawImage ``rgb8``, optional.
- ``/glareguard/status``       JSON: degraded (slow-down on), low-reliability ratios, latency per stage.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import numpy.typing as npt

from glareguard.errors import InputError, RecordingError, TransportError

COSTMAP_TOPIC = "/glareguard/costmap"
RELIABILITY_TOPIC = "/glareguard/reliability"
RGB_TOPIC = "/glareguard/rgb"
STATUS_TOPIC = "/glareguard/status"

STATUS_SCHEMA: dict[str, Any] = {
    "type": "object",
    "title": "glareguard.Status",
    "properties": {
        "stamp_ns": {"type": "integer"},
        "frame_index": {"type": "integer"},
        "degraded": {"type": "boolean", "description": "slow-down trigger on"},
        "low_reliability_ratio": {"type": "number"},
        "smoothed_low_reliability_ratio": {"type": "number"},
        "latency_ms": {"type": "object", "additionalProperties": {"type": "number"}},
    },
}


def _timestamp(stamp_ns: int) -> Any:
    from foxglove.messages import Timestamp

    if stamp_ns < 0:
        raise InputError(f"stamp_ns must be >= 0, got {stamp_ns}")
    return Timestamp(sec=stamp_ns // 1_000_000_000, nsec=stamp_ns % 1_000_000_000)


def costmap_grid(
    costs: npt.NDArray[np.uint8],
    resolution_m: float,
    origin_xy_m: tuple[float, float],
    stamp_ns: int,
    frame_id: str = "map",
) -> Any:
    """A ``foxglove.Grid`` of Nav2 cost codes (uint8 (H, W), row = y index)."""
    from foxglove.messages import (
        Grid,
        PackedElementField,
        PackedElementFieldNumericType,
        Pose,
        Quaternion,
        Vector2,
        Vector3,
    )

    arr = np.asarray(costs)
    if arr.dtype != np.uint8 or arr.ndim != 2 or arr.size == 0:
        raise InputError(f"costs must be a non-empty uint8 (H, W) array, got {arr.dtype} {arr.shape}")
    if not np.isfinite(resolution_m) or resolution_m <= 0:
        raise InputError(f"resolution_m must be positive, got {resolution_m}")
    width = arr.shape[1]
    return Grid(
        timestamp=_timestamp(stamp_ns),
        frame_id=frame_id,
        pose=Pose(
            position=Vector3(x=float(origin_xy_m[0]), y=float(origin_xy_m[1]), z=0.0),
            orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0),
        ),
        column_count=width,
        cell_size=Vector2(x=float(resolution_m), y=float(resolution_m)),
        row_stride=width,
        cell_stride=1,
        fields=[PackedElementField(name="cost", offset=0, type=PackedElementFieldNumericType.Uint8)],
        data=np.ascontiguousarray(arr).tobytes(),
    )


def reliability_image(reliability: npt.NDArray[np.float32], stamp_ns: int, frame_id: str = "camera") -> Any:
    """A ``foxglove.RawImage`` (32FC1) of a float32 (H, W) reliability map in [0, 1]."""
    from foxglove.messages import RawImage

    arr = np.asarray(reliability)
    if arr.dtype != np.float32 or arr.ndim != 2 or arr.size == 0:
        raise InputError(f"reliability must be float32 (H, W), got {arr.dtype} {arr.shape}")
    if not np.all(np.isfinite(arr)) or arr.min() < 0.0 or arr.max() > 1.0:
        raise InputError("reliability must be finite and in [0, 1]")
    height, width = arr.shape
    return RawImage(
        timestamp=_timestamp(stamp_ns),
        frame_id=frame_id,
        width=width,
        height=height,
        encoding="32FC1",
        step=width * 4,
        data=np.ascontiguousarray(arr, dtype="<f4").tobytes(),
    )


class _Subscriptions:
    """Server listener: which topics have at least one subscribed client (a ServerListener)."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._count: dict[str, int] = {}

    def on_subscribe(self, client: Any, channel: Any) -> None:
        with self._cond:
            self._count[channel.topic] = self._count.get(channel.topic, 0) + 1
            self._cond.notify_all()

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        with self._cond:
            self._count[channel.topic] = max(0, self._count.get(channel.topic, 0) - 1)

    def subscribed(self, topic: str) -> bool:
        with self._cond:
            return self._count.get(topic, 0) > 0

    def wait(self, topic: str, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while self._count.get(topic, 0) == 0:
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(left)
            return True


class FoxgloveView:
    """A Foxglove WebSocket server (``port`` 0 = any free port) and/or an MCAP file of the same topics.

    Use as a context manager or call ``close()``; the MCAP file is only valid after ``close()``.
    """

    def __init__(
        self,
        *,
        serve: bool = True,
        host: str = "127.0.0.1",
        port: int = 8765,
        mcap_path: Path | None = None,
        name: str = "glareguard",
    ) -> None:
        import foxglove
        from foxglove.channels import GridChannel, RawImageChannel

        if not serve and mcap_path is None:
            raise InputError("FoxgloveView needs serve=True or an mcap_path")
        self._ctx = foxglove.Context()
        self._server: Any = None
        self._mcap: Any = None
        self.subscriptions = _Subscriptions()
        try:
            if serve:
                self._server = foxglove.start_server(
                    name=name,
                    host=host,
                    port=port,
                    context=self._ctx,
                    server_listener=self.subscriptions,  # type: ignore[arg-type]  # structural, untyped args
                )
        except Exception as exc:
            raise TransportError(f"cannot start the Foxglove server on {host}:{port}: {exc}") from exc
        try:
            if mcap_path is not None:
                self._mcap = foxglove.open_mcap(Path(mcap_path), context=self._ctx)
        except Exception as exc:
            self.close()
            raise RecordingError(f"cannot open MCAP file {mcap_path}: {exc}") from exc
        self._costmap = GridChannel(COSTMAP_TOPIC, context=self._ctx)
        self._reliability = RawImageChannel(RELIABILITY_TOPIC, context=self._ctx)
        self._rgb = RawImageChannel(RGB_TOPIC, context=self._ctx)
        self._status = foxglove.Channel(STATUS_TOPIC, schema=STATUS_SCHEMA, context=self._ctx)
        self._raw: dict[str, Any] = {}

    @property
    def port(self) -> int:
        if self._server is None:
            raise TransportError("this FoxgloveView does not serve WebSocket clients")
        return int(self._server.port)

    def wait_for_subscriber(self, topic: str, timeout_s: float) -> bool:
        """Block until a WebSocket client subscribed ``topic`` (True) or ``timeout_s`` passed (False)."""
        return self.subscriptions.wait(topic, timeout_s)

    def log_costmap(
        self,
        costs: npt.NDArray[np.uint8],
        resolution_m: float,
        origin_xy_m: tuple[float, float],
        stamp_ns: int,
        frame_id: str = "map",
    ) -> None:
        self._costmap.log(
            costmap_grid(costs, resolution_m, origin_xy_m, stamp_ns, frame_id), log_time=stamp_ns
        )

    def log_reliability(
        self, reliability: npt.NDArray[np.float32], stamp_ns: int, frame_id: str = "camera"
    ) -> None:
        self._reliability.log(reliability_image(reliability, stamp_ns, frame_id), log_time=stamp_ns)

    def log_rgb(self, rgb: npt.NDArray[np.uint8], stamp_ns: int, frame_id: str = "camera") -> None:
        from foxglove.messages import RawImage

        arr = np.asarray(rgb)
        if arr.dtype != np.uint8 or arr.ndim != 3 or arr.shape[2] != 3:
            raise InputError(f"rgb must be uint8 (H, W, 3), got {arr.dtype} {arr.shape}")
        h, w, _ = arr.shape
        img = RawImage(
            timestamp=_timestamp(stamp_ns),
            frame_id=frame_id,
            width=w,
            height=h,
            encoding="rgb8",
            step=w * 3,
            data=np.ascontiguousarray(arr).tobytes(),
        )
        self._rgb.log(img, log_time=stamp_ns)

    def log_status(
        self,
        stamp_ns: int,
        degraded: bool,
        low_reliability_ratio: float,
        smoothed_low_reliability_ratio: float,
        latency_ms: dict[str, float],
        frame_index: int = 0,
    ) -> None:
        self._status.log(
            {
                "stamp_ns": int(stamp_ns),
                "frame_index": int(frame_index),
                "degraded": bool(degraded),
                "low_reliability_ratio": float(low_reliability_ratio),
                "smoothed_low_reliability_ratio": float(smoothed_low_reliability_ratio),
                "latency_ms": {k: float(v) for k, v in latency_ms.items()},
            },
            log_time=stamp_ns,
        )

    def log_raw(self, key: str, payload: bytes, log_time_ns: int) -> None:
        """Record a raw bus payload on channel ``/<key>`` (encoding msgpack), for replay and inspection."""
        import foxglove

        channel = self._raw.get(key)
        if channel is None:
            kind = key.rsplit("/", 2)
            name = kind[-2] if len(kind) >= 2 and kind[-2] == "status" else kind[-1]
            schema = foxglove.Schema(name=f"glareguard.{name}", encoding="", data=b"")
            channel = foxglove.Channel(
                "/" + key, schema=schema, message_encoding="msgpack", context=self._ctx
            )
            self._raw[key] = channel
        channel.log(payload, log_time=log_time_ns)

    def close(self) -> None:
        if self._mcap is not None:
            self._mcap.close()
            self._mcap = None
        if self._server is not None:
            self._server.stop()
            self._server = None

    def __enter__(self) -> FoxgloveView:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()
