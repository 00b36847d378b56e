"""The channel table: every key of the wire, its message, who publishes it, who subscribes to it and
whether it is also a queryable. One table, from which the AsyncAPI document is generated
(``schemas.generate``) and against which the routers' ACL roles (``glareguard.deploy.acl``) and the
services' actual subscriptions are checked (tests/unit/schemas/test_channels.py).

Keys are ``glareguard/<robot>/<suffix>``; ``{service}`` stands for each service's own name.
"""

from __future__ import annotations

from dataclasses import dataclass

SERVICE = "{service}"  # publisher of the per-service keys: every service, each on its own name


@dataclass(frozen=True)
class Channel:
    suffix: str
    message: str | None  # None: a liveliness token, no payload
    publisher: str
    subscribers: tuple[str, ...]
    queryable: bool = False
    description: str = ""


CHANNELS: tuple[Channel, ...] = (
    Channel(
        "rgbd",
        "RgbdFrame",
        "source",
        ("reliability", "fusion"),
        description="RGB-D frames with intrinsics and camera pose, from the source service (a monitor "
        "with rgb_overlay: true also takes the newest one, on the robot's own host: no ACL role grants "
        "frames to readers, and links between hosts do not carry them)",
    ),
    Channel(
        "reliability",
        "ReliabilityMap",
        "reliability",
        ("fusion", "monitor"),
        description="quantised DRM-Net reliability maps, one per served frame",
    ),
    Channel(
        "costmap",
        "Costmap",
        "fusion",
        ("monitor", "compactor", "ros"),
        queryable=True,
        description="one costmap per fused frame (gated: false marks a frame drm_rgf fused without a "
        "reliability map); a queryable answers with the latest",
    ),
    Channel(
        "costmap/zlib",
        "Costmap",
        "compactor",
        (),
        description="the same costmaps, b'GGZ1' + zlib of the msgpack payload (schemas.encoding), for "
        "subscribers across slow links (the viewer and edge-link ACL roles)",
    ),
    Channel(
        "slowdown",
        "SlowdownTrigger",
        "fusion",
        ("monitor", "ros"),
        queryable=True,
        description="slow-down trigger on every transition and once a second; a queryable answers with "
        "the latest",
    ),
    Channel(
        "status/{service}",
        "Heartbeat",
        SERVICE,
        ("monitor",),
        description="service heartbeats (state, mode, counters)",
    ),
    Channel(
        "alive/{service}",
        None,
        SERVICE,
        ("monitor",),
        description="Zenoh liveliness token held by each running service (no payload)",
    ),
)


def subscriptions_of(service: str) -> set[str]:
    """Suffixes ``service`` subscribes to (``status/*`` style for the per-service keys)."""
    return {c.suffix.replace(SERVICE, "*") for c in CHANNELS if service in c.subscribers}


def publications_of(service: str) -> set[str]:
    """Suffixes ``service`` publishes (its own name in the per-service keys)."""
    out = set()
    for c in CHANNELS:
        if c.message is None:
            continue
        if c.publisher == service:
            out.add(c.suffix)
        elif c.publisher == SERVICE:
            out.add(c.suffix.replace(SERVICE, service))
    return out
