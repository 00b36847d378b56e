"""The Zenoh transport on loopback: router + peers, no multicast, explicit endpoints."""

from __future__ import annotations

import pytest

from glareguard.bus import BusSettings, Sample
from glareguard.bus.transport import Publisher, Subscription
from glareguard.bus.zenoh_transport import ZenohTransport
from glareguard.errors import TransportError
from tests.integration.conftest import wait_for


def test_pub_sub_query_liveliness_over_a_router(router_endpoint: str) -> None:
    router = BusSettings(mode="router", listen=[router_endpoint], connect=[])
    peer = BusSettings(mode="peer", connect=[router_endpoint])
    with ZenohTransport(router), ZenohTransport(peer) as a, ZenohTransport(peer) as b:
        watch = b.liveliness("t/alive/*")
        sub = b.subscribe("t/data", capacity=300)
        pub = a.publisher("t/data")
        token = a.liveliness_token("t/alive/a")
        wait_for(lambda: watch.alive() == {"t/alive/a"}, 5.0, "liveliness token")
        payload = bytes(range(256)) * 224  # 57 KB, the burst size of docs/design.md section 5 (DROP lost it)

        # the subscription is declared before the first put, but routing may need a moment: probe first
        def probe() -> Sample | None:
            pub.put(b"probe")
            return sub.recv(timeout_s=0.05)

        wait_for(probe, 5.0, "first sample")
        sub.drain()
        for _ in range(200):
            pub.put(payload)
        got = [sub.recv(timeout_s=5.0) for _ in range(200)]
        assert all(g is not None and g.payload == payload for g in got), "BLOCK publisher must not drop"
        a.queryable("t/latest", lambda sel: [("t/latest", b"newest")])
        replies = wait_for(lambda: b.query("t/latest", timeout_s=1.0), 5.0, "queryable reply")
        assert [r.payload for r in replies] == [b"newest"]
        token.close()
        wait_for(lambda: watch.alive() == set(), 5.0, "token withdrawal")


def test_unreachable_router_and_bad_config_raise_transport_error(router_endpoint: str) -> None:
    with pytest.raises(TransportError):
        ZenohTransport(BusSettings(mode="client", connect=[router_endpoint]))
    with pytest.raises(TransportError):
        ZenohTransport(BusSettings(mode="peer", listen=["bogus/endpoint"], connect=[]))


def _shm_settings(router_endpoint: str, pool_bytes: int) -> tuple[BusSettings, BusSettings]:
    """A router and a peer with Zenoh shared memory on; the peer's pool holds ``pool_bytes``."""
    shm = {"transport/shared_memory/enabled": True}
    router = BusSettings(mode="router", listen=[router_endpoint], connect=[], overrides=shm)
    peer = BusSettings(
        mode="peer",
        listen=["tcp/127.0.0.1:0"],
        connect=[router_endpoint],
        overrides=shm,
        shm_pool_bytes=pool_bytes,
    )
    return router, peer


def _routed(pub: Publisher, sub: Subscription) -> None:
    """Wait until ``pub``'s samples reach ``sub`` (declared before, but routing may need a moment)."""

    def probe() -> Sample | None:
        pub.put(b"probe")
        return sub.recv(timeout_s=0.05)

    wait_for(probe, 5.0, "first sample")


@pytest.mark.parametrize("pool_bytes", [8 * 1024 * 1024, 0, 100_000], ids=["pool", "no-pool", "too-small"])
def test_large_payloads_through_shared_memory_arrive_whole(router_endpoint: str, pool_bytes: int) -> None:
    """Frames-sized payloads from a shared-memory pool reach a peer on this host byte for byte; without a
    pool, or larger than it, they go as ordinary puts; small payloads never use it."""
    router, peer = _shm_settings(router_endpoint, pool_bytes)
    with ZenohTransport(router), ZenohTransport(peer) as a, ZenohTransport(peer) as b:
        sub = b.subscribe("t/frames", capacity=64)
        pub = a.publisher("t/frames")
        _routed(pub, sub)
        sub.drain()
        frames = [bytes([i]) * 1_700_000 + bytes(range(256)) for i in range(40)]
        for f in frames:
            pub.put(f)
        got = [sub.recv(timeout_s=5.0) for _ in frames]
        assert [g.payload if g is not None else None for g in got] == frames
        assert a.shm.shm_puts + a.shm.plain_puts == 40
        if pool_bytes >= 2_000_000:
            # a burst can outrun the pool (buffers come back once the subscriber drops them): those
            # frames go as ordinary puts, and still arrive
            assert a.shm.shm_puts >= 4
        else:
            assert a.shm.shm_puts == 0 and a.shm.plain_puts == 40


@pytest.mark.parametrize("pool_bytes", [8 * 1024 * 1024, 0], ids=["pool", "no-pool"])
def test_a_newest_only_subscription_hands_out_bytes_of_the_newest_sample(
    router_endpoint: str, pool_bytes: int
) -> None:
    """Capacity 1 keeps the received buffer and copies it when read: what a reader gets is the newest
    sample's bytes, whole, through recv, try_recv and drain alike; the pool keeps serving."""
    router, peer = _shm_settings(router_endpoint, pool_bytes)
    with ZenohTransport(router), ZenohTransport(peer) as a, ZenohTransport(peer) as b:
        sub = b.subscribe("t/newest", capacity=1)
        pub = a.publisher("t/newest")
        _routed(pub, sub)
        frames = [bytes([i]) * 1_500_000 + bytes(range(256)) for i in range(30)]
        for f in frames:
            pub.put(f)
        last = frames[-1]
        wait_for(lambda: sub.received >= 31, 5.0, "every sample received")
        got = sub.try_recv()
        assert got is not None and type(got.payload) is bytes and got.payload == last
        assert sub.overwritten >= 28  # the ring kept only the newest: the rest were never read
        pub.put(frames[0])
        first = sub.recv(timeout_s=5.0)
        assert first is not None and type(first.payload) is bytes and first.payload == frames[0]
        pub.put(frames[1])
        wait_for(lambda: sub.received >= 33, 5.0, "one more sample")
        drained = sub.drain()
        assert [type(s.payload) for s in drained] == [bytes] and drained[0].payload == frames[1]
        if pool_bytes:
            assert a.shm.shm_puts >= 4  # held buffers go back to the pool once read or overwritten
