"""A WebSocket client (the ``websockets`` package) receives live grids from ``FoxgloveView``.

The client speaks the Foxglove WebSocket protocol itself and decodes the protobuf payload with the
schema the server advertised, so neither side of the check is glareguard code.
"""

from __future__ import annotations

import asyncio
import base64
import json
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import websockets
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory  # type: ignore[import-untyped]
from websockets.typing import Subprotocol

from glareguard.errors import InputError
from glareguard.interop.foxglove_view import COSTMAP_TOPIC, RELIABILITY_TOPIC, STATUS_TOPIC, FoxgloveView

TIMEOUT_S = 10.0


def _message_class(channel: dict[str, Any]) -> Any:
    assert channel["encoding"] == "protobuf" and channel["schemaEncoding"] == "protobuf"
    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool = descriptor_pool.DescriptorPool()
    for fd in fds.file:
        pool.Add(fd)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))


async def _advertised(ws: Any) -> dict[str, dict[str, Any]]:
    channels: dict[str, dict[str, Any]] = {}
    while not {COSTMAP_TOPIC, RELIABILITY_TOPIC, STATUS_TOPIC} <= channels.keys():
        msg = json.loads(await asyncio.wait_for(ws.recv(), TIMEOUT_S))
        if msg["op"] == "advertise":
            channels.update({c["topic"]: c for c in msg["channels"]})
    return channels


async def _message_data(ws: Any) -> tuple[int, int, bytes]:
    while True:
        frame = await asyncio.wait_for(ws.recv(), TIMEOUT_S)
        if isinstance(frame, bytes) and frame[0] == 0x01:  # opcode MessageData
            sub_id, log_time = struct.unpack_from("<IQ", frame, 1)
            return sub_id, log_time, frame[13:]


def test_client_receives_live_grids_and_reliability() -> None:
    costs = [np.full((30, 40), v, np.uint8) for v in (0, 128, 254)]
    for i, c in enumerate(costs):
        c[i, 2 * i] = 255
    rel = np.linspace(0.0, 1.0, 12, dtype=np.float32).reshape(3, 4)

    async def scenario(view: FoxgloveView) -> None:
        async with websockets.connect(
            f"ws://127.0.0.1:{view.port}", subprotocols=[Subprotocol("foxglove.sdk.v1")]
        ) as ws:
            channels = await _advertised(ws)
            grid_cls = _message_class(channels[COSTMAP_TOPIC])
            image_cls = _message_class(channels[RELIABILITY_TOPIC])
            subs = [
                {"id": 1, "channelId": channels[COSTMAP_TOPIC]["id"]},
                {"id": 2, "channelId": channels[RELIABILITY_TOPIC]["id"]},
                {"id": 3, "channelId": channels[STATUS_TOPIC]["id"]},
            ]
            await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
            for topic in (COSTMAP_TOPIC, RELIABILITY_TOPIC, STATUS_TOPIC):
                assert await asyncio.to_thread(view.wait_for_subscriber, topic, TIMEOUT_S)
            for i, c in enumerate(costs):
                view.log_costmap(c, 0.05, (-1.0, -0.75), stamp_ns=1_000 + i, frame_id="odom")
            view.log_reliability(rel, stamp_ns=2_000)
            view.log_status(
                3_000,
                degraded=True,
                low_reliability_ratio=0.4,
                smoothed_low_reliability_ratio=0.35,
                latency_ms={"fusion": 2.5},
            )
            got: dict[int, list[tuple[int, bytes]]] = {1: [], 2: [], 3: []}
            while len(got[1]) < 3 or not got[2] or not got[3]:
                sub_id, log_time, payload = await _message_data(ws)
                got[sub_id].append((log_time, payload))
            for i, (log_time, payload) in enumerate(got[1]):
                grid = grid_cls.FromString(payload)
                assert log_time == 1_000 + i and grid.timestamp.nanos == 1_000 + i
                assert grid.frame_id == "odom" and grid.column_count == 40 and grid.row_stride == 40
                assert grid.cell_stride == 1 and grid.cell_size.x == pytest.approx(0.05)
                assert (grid.pose.position.x, grid.pose.position.y) == (-1.0, -0.75)
                assert [f.name for f in grid.fields] == ["cost"]
                cells = np.frombuffer(grid.data, np.uint8).reshape(30, 40)
                assert np.array_equal(cells, costs[i])
            image = image_cls.FromString(got[2][0][1])
            assert (image.width, image.height, image.encoding, image.step) == (4, 3, "32FC1", 16)
            assert np.array_equal(np.frombuffer(image.data, "<f4").reshape(3, 4), rel)
            status = json.loads(got[3][0][1])
            assert status["degraded"] is True and status["latency_ms"] == {"fusion": 2.5}

    with FoxgloveView(port=0) as view:
        asyncio.run(scenario(view))


def test_mcap_recording_has_every_topic(tmp_path: Path) -> None:
    from mcap.reader import make_reader

    path = tmp_path / "view.mcap"
    with FoxgloveView(serve=False, mcap_path=path) as view:
        view.log_costmap(np.zeros((2, 3), np.uint8), 0.1, (0.0, 0.0), stamp_ns=5)
        view.log_reliability(np.ones((2, 2), np.float32), stamp_ns=6)
        view.log_status(7, False, 0.0, 0.0, {})
    with path.open("rb") as fh:
        msgs = [
            (ch.topic, schema.name if schema else None, m.log_time)
            for schema, ch, m in make_reader(fh).iter_messages()
        ]
    assert msgs == [
        (COSTMAP_TOPIC, "foxglove.Grid", 5),
        (RELIABILITY_TOPIC, "foxglove.RawImage", 6),
        (STATUS_TOPIC, "glareguard.Status", 7),
    ]


def test_bad_inputs(tmp_path: Path) -> None:
    with pytest.raises(InputError):
        FoxgloveView(serve=False)
    with FoxgloveView(serve=False, mcap_path=tmp_path / "x.mcap") as view:
        with pytest.raises(InputError):
            view.log_costmap(np.zeros((2, 3), np.int16), 0.1, (0.0, 0.0), stamp_ns=5)
        with pytest.raises(InputError):
            view.log_reliability(np.full((2, 2), 1.5, np.float32), stamp_ns=6)
        with pytest.raises(InputError):
            view.log_costmap(np.zeros((2, 3), np.uint8), 0.1, (0.0, 0.0), stamp_ns=-1)
