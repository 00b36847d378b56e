"""The monitor's Prometheus exposition, built with ``prometheus_client`` from a ``FleetState``.

A custom collector (``FleetCollector``) reads the fleet on every scrape, so nothing is kept twice;
every sample carries ``robot="<id>"`` except ``glareguard_fleet_healthy`` (the fleet as a whole).
Latency is in seconds, as gauges labelled ``percentile`` (a sliding window, not a cumulative summary).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable

from prometheus_client import CONTENT_TYPE_PLAIN_0_0_4, generate_latest
from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily, InfoMetricFamily, Metric
from prometheus_client.registry import CollectorRegistry

from glareguard.services.monitor.latency import QUANTILES
from glareguard.services.monitor.state import REASONS, FleetState, MonitorState

CONTENT_TYPE = CONTENT_TYPE_PLAIN_0_0_4


class FleetCollector:
    """A ``prometheus_client`` collector over every robot of ``fleet`` (read at each scrape)."""

    def __init__(self, fleet: FleetState, clock: Callable[[], float] = time.monotonic) -> None:
        self.fleet = fleet
        self.clock = clock

    def describe(self) -> Iterable[Metric]:
        return []  # the families depend on what has arrived; nothing to check at registration

    def collect(self) -> Iterable[Metric]:
        now = self.clock()
        R = ["robot"]
        g = {
            "healthy": GaugeMetricFamily(
                "glareguard_pipeline_healthy",
                "1 when the robot's pipeline is healthy (see /health)",
                labels=R,
            ),
            "reason": GaugeMetricFamily(
                "glareguard_health_reason",
                "1 while that reason makes the robot's /health degraded, else 0",
                labels=[*R, "reason"],
            ),
            "svc": GaugeMetricFamily(
                "glareguard_service_healthy",
                "1 when the service is alive, fresh and ok",
                labels=[*R, "service"],
            ),
            "hb_age": GaugeMetricFamily(
                "glareguard_heartbeat_age_seconds",
                "seconds since the service's last heartbeat",
                labels=[*R, "service"],
            ),
            "cm_age": GaugeMetricFamily(
                "glareguard_costmap_age_seconds", "seconds since the last costmap arrived", labels=R
            ),
            "gated": GaugeMetricFamily(
                "glareguard_gated_share",
                "share of the costmaps of the gate window fused with the method's reliability gate "
                "(absent when none arrived in the window)",
                labels=R,
            ),
            "in_window": GaugeMetricFamily(
                "glareguard_costmaps_in_window", "costmaps received in the gate window", labels=R
            ),
            "ungated_in_window": GaugeMetricFamily(
                "glareguard_ungated_costmaps_in_window",
                "costmaps of the gate window fused without the reliability gate",
                labels=R,
            ),
            "reused_in_window": GaugeMetricFamily(
                "glareguard_reused_map_costmaps_in_window",
                "costmaps of the gate window gated by another frame's reliability map (fusion's reuse)",
                labels=R,
            ),
            "offset": GaugeMetricFamily(
                "glareguard_reliability_offset_max_seconds",
                "largest capture-time distance between a costmap's frame and the frame of the reliability "
                "map that gated it, over the gate window (absent when no map gated one)",
                labels=R,
            ),
            "latency": GaugeMetricFamily(
                "glareguard_latency_seconds",
                "latency percentiles per stage over the sliding window (end_to_end: capture to monitor)",
                labels=[*R, "stage", "percentile"],
            ),
            "lat_n": GaugeMetricFamily(
                "glareguard_latency_window_samples",
                "samples per stage in the latency sliding window",
                labels=[*R, "stage"],
            ),
            "sd": GaugeMetricFamily(
                "glareguard_slowdown_active", "1 while fusion's slow-down trigger is active", labels=R
            ),
            "sd_eff": GaugeMetricFamily(
                "glareguard_slowdown_effective_active",
                "1 while a slow-down is due: fusion's trigger active or /health degraded",
                labels=R,
            ),
            "ratio": GaugeMetricFamily(
                "glareguard_low_reliability_ratio",
                "smoothed low-reliability pixel ratio from fusion's trigger",
                labels=R,
            ),
            "sd_ungated": GaugeMetricFamily(
                "glareguard_slowdown_ungated_share",
                "fusion's share of the costmaps of the last second fused without the reliability gate",
                labels=R,
            ),
        }
        info = InfoMetricFamily(
            "glareguard_costmap", "the latest costmap's method, frame and gating", labels=R
        )
        messages = CounterMetricFamily(
            "glareguard_monitor_messages", "messages the monitor received or rejected", labels=[*R, "kind"]
        )
        events = CounterMetricFamily(
            "glareguard_service_events",
            "counters reported in service heartbeats",
            labels=[*R, "service", "counter"],
        )
        fleet_ok = True
        for rid, state in self.fleet.robots.items():
            fleet_ok &= self._robot(rid, state, now, g, info, messages, events)
        fleet = GaugeMetricFamily("glareguard_fleet_healthy", "1 when every watched robot is healthy")
        fleet.add_metric([], float(fleet_ok))
        return [*g.values(), info, messages, events, fleet]

    @staticmethod
    def _robot(
        rid: str,
        state: MonitorState,
        now: float,
        g: dict[str, GaugeMetricFamily],
        info: InfoMetricFamily,
        messages: CounterMetricFamily,
        events: CounterMetricFamily,
    ) -> bool:
        health = state.health(now)
        ok = bool(health["status"] == "ok")
        g["healthy"].add_metric([rid], float(ok))
        for reason in REASONS:
            g["reason"].add_metric([rid, reason], float(reason in health["reasons"]))
        for name, e in health["services"].items():
            g["svc"].add_metric([rid, name], float(e["healthy"]))
            if e["heartbeat_age_s"] is not None:
                g["hb_age"].add_metric([rid, name], float(e["heartbeat_age_s"]))
        if health["costmap_age_s"] is not None:
            g["cm_age"].add_metric([rid], float(health["costmap_age_s"]))
        if health["gated_share"] is not None:
            g["gated"].add_metric([rid], float(health["gated_share"]))
        g["in_window"].add_metric([rid], float(health["costmaps_in_window"]))
        g["ungated_in_window"].add_metric([rid], float(health["ungated_in_window"]))
        g["reused_in_window"].add_metric([rid], float(health["reused_in_window"]))
        if health["max_reliability_offset_ms"] is not None:
            g["offset"].add_metric([rid], float(health["max_reliability_offset_ms"]) / 1000.0)
        cm = state.costmap()
        if cm is not None:
            info.add_metric(
                [rid],
                {"method": cm.method, "frame_id": cm.frame_id, "gated": "true" if cm.gated else "false"},
            )
        for stage, v in state.latency.summary(now).items():
            g["lat_n"].add_metric([rid, stage], v["count"])
            for q in QUANTILES:
                g["latency"].add_metric([rid, stage, str(q)], v[f"p{q}"] / 1000.0)
        slow = state.slowdown(now)
        g["sd_eff"].add_metric([rid], float(slow["effective_active"]))
        if slow["known"]:
            g["sd"].add_metric([rid], float(slow["active"]))
            g["ratio"].add_metric([rid], float(slow["ratio"]))
            g["sd_ungated"].add_metric([rid], float(slow["ungated_share"]))
        counters, service_counters = state.counter_snapshot()
        for kind, n in counters.items():
            messages.add_metric([rid, kind], float(n))
        for service, c in service_counters.items():
            for name, n in c.items():
                events.add_metric([rid, service, name], float(n))
        return ok


def fleet_registry(fleet: FleetState, clock: Callable[[], float] = time.monotonic) -> CollectorRegistry:
    """A registry holding only the fleet's collector (no process or platform metrics)."""
    registry = CollectorRegistry()
    registry.register(FleetCollector(fleet, clock))
    return registry


def exposition(fleet: FleetState | MonitorState, now: float | None = None) -> str:
    """Text exposition 0.0.4 of ``fleet`` (a single state is a one-robot fleet) at ``now``."""
    f = fleet if isinstance(fleet, FleetState) else FleetState.of(fleet)
    t = time.monotonic() if now is None else now
    return generate_latest(fleet_registry(f, lambda: t)).decode("utf-8")
