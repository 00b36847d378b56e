"""Ring buffer, key matching and the in-memory transport (the stand-in nodes are unit-tested on)."""

from __future__ import annotations

import threading

import pytest

from glareguard.bus import MemoryHub, MemoryTransport, RingBuffer, Sample
from glareguard.bus.keyexpr import intersects
from glareguard.errors import TransportError


def s(n: int) -> Sample:
    return Sample(key="k", payload=bytes([n]))


def test_ring_keeps_the_newest_and_counts_overwrites() -> None:
    ring = RingBuffer(2)
    for n in range(5):
        ring.push(s(n))
    assert ring.received == 5 and ring.overwritten == 3
    assert [x.payload for x in ring.drain()] == [b"\x03", b"\x04"]
    assert ring.try_recv() is None
    assert ring.recv(timeout_s=0.01) is None


def test_ring_recv_wakes_on_push_and_on_close() -> None:
    ring = RingBuffer(1)
    got: list[Sample | None] = []
    t = threading.Thread(target=lambda: got.append(ring.recv(timeout_s=5.0)))
    t.start()
    ring.push(s(9))
    t.join(timeout=5.0)
    assert got[0] is not None and got[0].payload == b"\x09"
    t = threading.Thread(target=lambda: got.append(ring.recv(timeout_s=5.0)))
    t.start()
    ring.close()
    t.join(timeout=5.0)
    assert not t.is_alive() and got[1] is None
    with pytest.raises(ValueError):
        RingBuffer(0)


@pytest.mark.parametrize(
    ("expr", "key", "hit"),
    [
        ("a/b/c", "a/b/c", True),
        ("a/*/c", "a/b/c", True),
        ("a/*", "a/b/c", False),
        ("a/**", "a/b/c", True),
        ("a/**", "a", True),
        ("**/c", "a/b/c", True),
        ("a/**/c", "a/c", True),
        ("a/b", "a/bc", False),
        ("glareguard/r1/status/*", "glareguard/r1/status/fusion", True),
        ("glareguard/r1/status/*", "glareguard/r2/status/fusion", False),
    ],
)
def test_key_expression_matching(expr: str, key: str, hit: bool) -> None:
    assert intersects(expr, key) is hit


def test_pub_sub_query_liveliness_across_transports() -> None:
    hub = MemoryHub()
    with MemoryTransport(hub) as a, MemoryTransport(hub) as b:
        sub = b.subscribe("x/*", capacity=3)
        pub = a.publisher("x/y")
        pub.put(b"1")
        a.publisher("z/y").put(b"ignored")
        got = sub.recv(timeout_s=1.0)
        assert got is not None and (got.key, got.payload) == ("x/y", b"1")
        a.queryable("x/latest", lambda sel: [("x/latest", b"L:" + sel.encode())])
        assert [r.payload for r in b.query("x/latest")] == [b"L:x/latest"]
        assert b.query("nothing/here") == []
        watch = b.liveliness("alive/*")
        token = a.liveliness_token("alive/fusion")
        assert watch.alive() == {"alive/fusion"}
        token.close()
        assert watch.alive() == set()
        a.liveliness_token("alive/source")
    # closing a transport drops its tokens and subscriptions, like a process exit
    with MemoryTransport(hub) as c:
        assert c.liveliness("alive/**").alive() == set()
    assert hub.subscriptions == []


def test_closed_handles_refuse_work() -> None:
    t = MemoryTransport()
    pub = t.publisher("a")
    t.close()
    with pytest.raises(TransportError):
        pub.put(b"x")
    with pytest.raises(TransportError):
        t.subscribe("a")
