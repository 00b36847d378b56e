"""Compact costmap encoding (schemas.encoding): round trip, refusal of foreign/truncated/bomb payloads;
the compactor service's relay."""

from __future__ import annotations

import time
import zlib

import numpy as np
import pytest

from glareguard.bus import MemoryHub, MemoryTransport
from glareguard.deploy.watch import Watcher
from glareguard.errors import SchemaError
from glareguard.schemas import codec
from glareguard.schemas.encoding import MAGIC, compress, costmap_key, decompress, payload_of
from glareguard.schemas.messages import Costmap, Header
from glareguard.services.compactor.node import CompactRelay


def costmap(seq: int, rows: int = 240) -> Costmap:
    costs = np.full((rows, rows), 255, np.uint8)
    costs[40:200, 40:200] = 0  # observed free space
    costs[100:110, 120:125] = 254  # an obstacle
    occ = np.where(costs == 255, -1, np.where(costs == 254, 100, 0)).astype(np.int8)
    return Costmap(
        header=Header(robot_id="r1", seq=seq, stamp_ns=time.time_ns()),
        resolution_m=0.05,
        origin_xy_m=(-6.0, -6.0),
        occupancy=occ,
        costs=costs,
        method="drm_rgf",
        low_reliability_ratio=0.0,
        degraded=False,
    )


def test_keys_per_encoding() -> None:
    assert costmap_key("r1") == "glareguard/r1/costmap"
    assert costmap_key("r1", "zlib") == "glareguard/r1/costmap/zlib"
    with pytest.raises(ValueError):
        costmap_key("r1", "lz4")  # type: ignore[arg-type]


def test_round_trip_is_exact_and_smaller() -> None:
    full = codec.encode(costmap(3))
    small = compress(full)
    assert small.startswith(MAGIC)
    assert decompress(small) == full
    assert payload_of(full, "full") is full
    assert len(small) * 10 < len(full)  # runs of unknown/free deflate well
    back = codec.decode(payload_of(small, "zlib"), Costmap)
    assert back.header.seq == 3 and np.array_equal(back.costs, costmap(3).costs)


def test_foreign_truncated_and_oversized_payloads_are_schema_errors() -> None:
    full = codec.encode(costmap(1))
    with pytest.raises(SchemaError, match="GGZ1"):
        decompress(full)
    with pytest.raises(SchemaError, match="truncated"):
        decompress(compress(full)[:-20])
    with pytest.raises(SchemaError, match="does not inflate"):
        decompress(MAGIC + b"not zlib at all")
    bomb = MAGIC + zlib.compress(b"\0" * 100_000)
    with pytest.raises(SchemaError, match="past 1000 bytes"):
        decompress(bomb, max_bytes=1000)


def test_relay_republishes_compact_and_a_zlib_watcher_reads_it() -> None:
    hub = MemoryHub()
    with MemoryTransport(hub) as fusion, MemoryTransport(hub) as relay_bus, MemoryTransport(hub) as edge:
        relay = CompactRelay(relay_bus, "r1")
        watcher = Watcher(edge, ["r1"], encoding="zlib")
        full_watcher = Watcher(edge, ["r1"], encoding="full")
        pub = fusion.publisher(costmap_key("r1"))
        for seq in (0, 1, 3):
            pub.put(codec.encode(costmap(seq)))
        assert relay.pump(0.0) == 3
        assert relay.relayed == 3 and relay.ratio is not None and relay.ratio > 10
        watcher.pump(0.0)
        full_watcher.pump(0.0)
        z = watcher.snapshot()["robots"]["r1"]
        f = full_watcher.snapshot()["robots"]["r1"]
        assert z["seq"]["received"] == f["seq"]["received"] == 3
        assert z["seq"]["missing"] == f["seq"]["missing"] == 1
        assert z["bad_messages"] == 0
        assert z["bytes_total"] == relay.bytes_out and f["bytes_total"] == relay.bytes_in
