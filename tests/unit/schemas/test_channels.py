"""The channel table is the wire: the ACL roles grant exactly what it says, each service subscribes and
publishes exactly its keys, every service name is declared once, and the AsyncAPI is generated from it."""

from __future__ import annotations

from typing import Any

import pytest

from glareguard.bus import MemoryHub, MemoryTransport
from glareguard.deploy.acl import ROLES
from glareguard.launch.registry import SERVICES
from glareguard.schemas import keys
from glareguard.schemas.channels import CHANNELS, SERVICE, publications_of, subscriptions_of
from glareguard.schemas.generate import asyncapi
from glareguard.schemas.messages import SERVICE_NAMES

RID = "r1"
PER_SERVICE = ("status", "alive")


class Recording(MemoryTransport):
    """The in-memory transport, noting every key a node publishes, subscribes, answers and watches."""

    def __init__(self, hub: MemoryHub) -> None:
        super().__init__(hub)
        self.published: set[str] = set()
        self.subscribed: set[str] = set()
        self.answered: set[str] = set()

    def publisher(self, key: str) -> Any:
        self.published.add(key)
        return super().publisher(key)

    def subscribe(self, key_expr: str, capacity: int = 1) -> Any:
        self.subscribed.add(key_expr)
        return super().subscribe(key_expr, capacity)

    def queryable(self, key_expr: str, handler: Any) -> Any:
        self.answered.add(key_expr)
        return super().queryable(key_expr, handler)


def _suffix(key: str) -> str:
    return key.removeprefix(f"{keys.PREFIX}/{RID}/")


def test_every_service_is_declared_once_and_named_on_the_wire() -> None:
    assert set(SERVICES) == set(SERVICE_NAMES)
    for ch in CHANNELS:
        for name in (ch.publisher, *ch.subscribers):
            assert name == SERVICE or name in SERVICES, (ch.suffix, name)


@pytest.mark.parametrize("service", ["source", "reliability", "fusion", "compactor"])
def test_acl_roles_grant_what_the_table_says(service: str) -> None:
    grants = ROLES[service].grants
    assert set(grants.get("publish", ())) == publications_of(service)
    assert set(grants.get("subscribe", ())) == subscriptions_of(service)
    queryables = {c.suffix for c in CHANNELS if c.queryable and c.publisher == service}
    assert set(grants.get("queryable", ())) == queryables
    assert grants.get("token") == (f"alive/{service}",)


def test_the_monitor_role_reads_every_channel_it_subscribes() -> None:
    grants = ROLES["monitor"].grants
    assert set(grants["subscribe"]) == subscriptions_of("monitor") - {"alive/*"}
    assert set(grants["watch"]) == {"alive/*"}
    assert set(grants["publish"]) == {"status/monitor"}


def _built(service: str) -> Recording:
    hub = MemoryHub()
    bus = Recording(hub)
    if service == "fusion":
        from glareguard.services.fusion.node import FusionNode
        from glareguard.services.fusion.node_settings import FusionServiceSettings

        FusionNode(FusionServiceSettings(robot_id=RID, warmup=False), bus)
    elif service == "reliability":
        from glareguard.services.reliability.node import ReliabilityNode
        from glareguard.services.reliability.node_settings import ReliabilityServiceSettings
        from tests.unit.services.fakes import FakeEstimator

        ReliabilityNode(ReliabilityServiceSettings(robot_id=RID, warmup=False), bus, FakeEstimator())
    elif service == "source":
        from glareguard.services.source.node import SourceNode
        from glareguard.services.source.settings import SourceSettings
        from tests.unit.services.test_source_node import Counting

        SourceNode(SourceSettings(robot_id=RID), bus, Counting(n=1))
    elif service == "compactor":
        from glareguard.services.compactor.node import CompactorNode, CompactorSettings

        CompactorNode(CompactorSettings(robot_id=RID), bus)
    elif service == "monitor":
        from glareguard.services.monitor.node import MonitorNode
        from glareguard.services.monitor.settings import MonitorSettings

        # its reliability-map subscription opens when a preview is due (at once) and ends with the preview
        MonitorNode(MonitorSettings(robot_id=RID), bus).pump(0.0)
    return bus


@pytest.mark.parametrize("service", ["source", "reliability", "fusion", "compactor", "monitor"])
def test_each_service_subscribes_and_publishes_its_channels(service: str) -> None:
    bus = _built(service)
    subscribed = {_suffix(k) for k in bus.subscribed}
    if service == "source":
        # lossless replays watch the costmaps to keep pace: off in this (default, live) flow
        assert subscribed == set()
    else:
        assert subscribed == subscriptions_of(service) - {"alive/*"}
    assert {_suffix(k) for k in bus.published} == publications_of(service)
    assert {_suffix(k) for k in bus.answered} == {
        c.suffix for c in CHANNELS if c.queryable and c.publisher == service
    }


def test_asyncapi_lists_every_channel_with_its_publisher_and_subscribers() -> None:
    doc = asyncapi()["channels"]
    addresses = {c["address"]: c for c in doc.values()}
    for ch in CHANNELS:
        entry = addresses[f"{keys.PREFIX}/{{robot_id}}/{ch.suffix}"]
        assert entry["x-subscribers"] == list(ch.subscribers) and entry["x-queryable"] == ch.queryable


def test_the_lists_of_service_names_derive_from_the_registry() -> None:
    from glareguard.deploy.harness import ROBOT_SERVICES as HARNESS
    from glareguard.deploy.zenoh_config import ROBOT_SERVICES as USERS
    from glareguard.launch.registry import START_ORDER
    from glareguard.services.monitor.settings import MonitorSettings

    assert HARNESS == ("fusion", "reliability", "source")
    assert set(USERS) == {"source", "reliability", "fusion", "compactor"}
    assert START_ORDER == ("monitor", "fusion", "reliability", "source")
    # the monitor (a lower layer than the registry) keeps its own default: it must match
    assert set(MonitorSettings().expected_services) == {n for n in START_ORDER if n != "monitor"}
