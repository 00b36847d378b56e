"""What the monitor knows about the pipeline; pure (no Zenoh, no FastAPI), fed by the node.

Health rules (``MonitorState.health``): a robot's pipeline is ``ok`` only when none of these holds,
otherwise it is ``degraded`` (the HTTP layer answers 503) and the body names every reason, as a
machine code in ``reasons`` and as text in ``problems``:

- ``ungated_frames``: of the costmaps received in the last ``gate_window_s``, more than
  ``max_ungated_share`` were fused without the method's reliability gate (``Costmap.gated`` false);
- ``reliability_reused``: of the same costmaps, more than ``max_reused_share`` were gated by another
  frame's reliability map (fusion's overload rule: ``Costmap.reliability_seq`` is not the frame's own
  seq), i.e. the reliability service keeps up with too few of the frames fused;
- ``no_costmap`` / ``costmap_stale``: no costmap yet, or the last one is older than ``costmap_stale_s``;
- ``service_missing``: an expected service has no liveliness token, no heartbeat yet or a stale one
  (older than ``max(heartbeat_stale_s, 3 x its period)``);
- ``service_not_ok``: an expected service reports a state other than ``ok``;
- ``fallback``: the latest costmap was fused in fusion's fallback (no reliability maps).
"""

from __future__ import annotations

import threading
import time
from collections import Counter, deque
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from glareguard.schemas.costcodes import (
    FREE_SPACE,
    INSCRIBED_INFLATED_OBSTACLE,
    LETHAL_OBSTACLE,
    NO_INFORMATION,
)
from glareguard.schemas.messages import Costmap, Heartbeat, ReliabilityMap, SlowdownTrigger
from glareguard.services.monitor.latency import LatencyWindow
from glareguard.services.monitor.settings import MonitorSettings

END_TO_END = "end_to_end"
REASONS = (
    "no_costmap",
    "costmap_stale",
    "fallback",
    "ungated_frames",
    "reliability_reused",
    "service_missing",
    "service_not_ok",
)
"""Every machine code ``health()["reasons"]`` can hold, most severe first."""
GATE_LOG_MAX = 100_000  # bound of the gate window's log (>= 1 s at any rate a host can fuse)


class _Gate(NamedTuple):
    """How one costmap of the gate window was gated."""

    mono: float
    gated: bool
    method: str
    camera: str
    reused: bool  # gated by another frame's reliability map
    offset_ms: float | None  # capture-time distance to that map's frame; None: no map


@dataclass(frozen=True)
class _Seen:
    heartbeat: Heartbeat
    received_mono: float


class MonitorState:
    """Thread-safe store of heartbeats, liveliness, latency, slow-down state and the latest maps."""

    def __init__(self, settings: MonitorSettings, robot_id: str | None = None) -> None:
        self.settings = settings
        self.robot_id = settings.robot_id if robot_id is None else robot_id
        self.latency = LatencyWindow(settings.latency_window_s, settings.latency_max_samples)
        self._lock = threading.Lock()
        self._heartbeats: dict[str, _Seen] = {}
        self._alive: set[str] = set()
        self._costmap: Costmap | None = None
        self._costmap_mono: float | None = None
        # each costmap of the last gate_window_s, oldest first
        self._gates: deque[_Gate] = deque(maxlen=GATE_LOG_MAX)
        # arrival time of each camera's newest costmap (a rig: the camera whose frame it folded in)
        self._camera_mono: dict[str, float] = {}
        self._reliability: npt.NDArray[np.float32] | None = None
        self._rgb: npt.NDArray[np.uint8] | None = None
        self._reliability_meta: dict[str, Any] = {}
        self._slowdown: SlowdownTrigger | None = None
        self._slowdown_mono: float | None = None
        self._transitions: deque[dict[str, Any]] = deque(maxlen=settings.transitions_kept)
        self.started_mono = time.monotonic()
        self.counters: dict[str, int] = {
            "costmaps_received": 0,
            "reliability_received": 0,
            "heartbeats_received": 0,
            "slowdown_received": 0,
            "bad_messages": 0,
        }

    # ---- ingestion -------------------------------------------------------------------------------
    def count(self, name: str, n: int = 1) -> None:
        with self._lock:
            self.counters[name] = self.counters.get(name, 0) + n

    def set_alive(self, services: set[str]) -> None:
        with self._lock:
            self._alive = set(services)

    def on_heartbeat(self, hb: Heartbeat, now: float | None = None) -> None:
        with self._lock:
            self._heartbeats[hb.service] = _Seen(hb, time.monotonic() if now is None else now)
            self.counters["heartbeats_received"] += 1

    def on_costmap(self, cm: Costmap, received_ns: int, now: float | None = None) -> None:
        """Record a costmap and its latency: capture stamp -> arrival here, plus each stage's timing."""
        t = time.monotonic() if now is None else now
        e2e_ms = max(0.0, (received_ns - cm.header.stamp_ns) / 1e6)
        self.latency.add(END_TO_END, e2e_ms, t)
        for stage, ms in cm.header.timings_ms.items():
            self.latency.add(stage, ms, t)
        with self._lock:
            self._costmap, self._costmap_mono = cm, t
            self._gates.append(
                _Gate(t, cm.gated, cm.method, cm.camera_id, cm.reused_map, cm.reliability_offset_ms)
            )
            self._camera_mono[cm.camera_id] = t
            while self._gates and self._gates[0].mono <= t - self.settings.gate_window_s:
                self._gates.popleft()
            self.counters["costmaps_received"] += 1

    def on_reliability(self, rm: ReliabilityMap, stride: int = 4) -> None:
        q = rm.reliability[::stride, ::stride]  # subsample first: only the preview is converted
        preview = q.astype(np.float32) * np.float32(1.0 / (255.0 if q.dtype == np.uint8 else 65535.0))
        with self._lock:
            self._reliability = preview
            self._reliability_meta = {
                "seq": rm.header.seq,
                "model_id": rm.model_id,
                "tau_r": rm.tau_r,
                "skipped_frames": rm.skipped_frames,
                "low_ratio": float(np.mean(preview < rm.tau_r)) if preview.size else 0.0,
            }

    def on_rgb(self, rgb: npt.NDArray[np.uint8], stride: int = 4) -> None:
        """Keep a downsampled colour image for the reliability overlay."""
        with self._lock:
            self._rgb = np.ascontiguousarray(rgb[::stride, ::stride])

    def on_slowdown(self, trig: SlowdownTrigger, now: float | None = None) -> None:
        t = time.monotonic() if now is None else now
        with self._lock:
            self._slowdown_mono = t
            prev = self._slowdown
            self.counters["slowdown_received"] += 1
            if prev is None or prev.active != trig.active or prev.reason != trig.reason:
                self._transitions.append(
                    {
                        "stamp_ns": trig.header.stamp_ns,
                        "seq": trig.header.seq,
                        "active": trig.active,
                        "reason": trig.reason,
                        "ratio": trig.ratio,
                        "ungated_share": trig.ungated_share,
                    }
                )
            self._slowdown = trig

    # ---- views -----------------------------------------------------------------------------------
    def health(self, now: float | None = None) -> dict[str, Any]:
        """This robot's health: ``status`` ok/degraded, ``reasons`` (codes of ``REASONS``), ``problems``
        (one text per finding, services' prefixed with their name), per-service entries, the costmap's
        age, method and gating, and the gated share of the last ``gate_window_s``; ``cameras``: per camera of
        the rig (``Costmap.camera_id``), its newest costmap's age, its gated share in the same window and
        whether it is fresh. A camera whose costmaps stopped while the costmap itself is fresh is a
        ``costmap_stale`` finding of its own."""
        t = time.monotonic() if now is None else now
        s = self.settings
        with self._lock:
            services: dict[str, Any] = {}
            service_findings: list[tuple[str, str]] = []  # (reason, text), in service order
            for name in s.expected_services:
                seen = self._heartbeats.get(name)
                alive = name in self._alive
                findings: list[tuple[str, str]] = []
                if not alive:
                    findings.append(("service_missing", "no liveliness token"))
                entry: dict[str, Any] = {"alive": alive}
                if seen is None:
                    findings.append(("service_missing", "no heartbeat yet"))
                    entry.update(heartbeat_age_s=None, state=None, mode=None)
                else:
                    age = t - seen.received_mono
                    limit = max(s.heartbeat_stale_s, 3.0 * seen.heartbeat.period_s)
                    entry.update(
                        heartbeat_age_s=round(age, 3),
                        state=seen.heartbeat.state,
                        mode=seen.heartbeat.mode,
                        detail=seen.heartbeat.detail,
                        counters=dict(seen.heartbeat.counters),
                    )
                    if age > limit:
                        findings.append(("service_missing", f"heartbeat stale ({age:.1f} s > {limit:.1f} s)"))
                    if seen.heartbeat.state != "ok":
                        text = f"state {seen.heartbeat.state}: {seen.heartbeat.detail}".rstrip(": ")
                        findings.append(("service_not_ok", text))
                entry["healthy"] = not findings
                entry["problems"] = [text for _, text in findings]
                entry["reasons"] = _unique(code for code, _ in findings)
                services[name] = entry
                service_findings.extend((code, f"{name}: {text}") for code, text in findings)
            cm = self._costmap
            costmap_age = None if self._costmap_mono is None else round(t - self._costmap_mono, 3)
            window = [g for g in self._gates if t - s.gate_window_s < g.mono <= t]
            camera_seen = dict(self._camera_mono)
        findings = []
        if costmap_age is None:
            findings.append(("no_costmap", "no costmap received yet"))
        elif costmap_age > s.costmap_stale_s:
            findings.append(
                ("costmap_stale", f"last costmap {costmap_age:.1f} s ago (limit {s.costmap_stale_s:g} s)")
            )
        fallback = bool(cm is not None and cm.fallback)
        if fallback:
            findings.append(("fallback", "fusion is in fallback (reliability maps missing or stale)"))
        ungated = [g.method for g in window if not g.gated]
        gated_share = None if not window else round(1.0 - len(ungated) / len(window), 4)
        if window and len(ungated) / len(window) > s.max_ungated_share:
            methods = ", ".join(sorted(Counter(ungated)))
            findings.append(
                (
                    "ungated_frames",
                    f"{len(ungated)} of {len(window)} costmaps in the last {s.gate_window_s:g} s were fused "
                    f"without reliability gating (method {methods}); more than "
                    f"{100 * s.max_ungated_share:g} % is not allowed",
                )
            )
        reuse = _reuse_of(window)
        if window and reuse["reused_in_window"] / len(window) > s.max_reused_share:
            findings.append(
                (
                    "reliability_reused",
                    f"{reuse['reused_in_window']} of {len(window)} costmaps in the last "
                    f"{s.gate_window_s:g} s were gated by another frame's reliability map (up to "
                    f"{reuse['max_reliability_offset_ms']:g} ms apart): the reliability service keeps up "
                    f"with too few frames; more than {100 * s.max_reused_share:g} % is not allowed",
                )
            )
        cameras: dict[str, Any] = {}
        for cam, seen_mono in sorted(camera_seen.items()):
            mine = [g for g in window if g.camera == cam]
            n_ungated = sum(1 for g in mine if not g.gated)
            cam_age = round(t - seen_mono, 3)
            stale = cam_age > s.costmap_stale_s
            cameras[cam] = {
                "costmap_age_s": cam_age,
                "gated_share": None if not mine else round(1.0 - n_ungated / len(mine), 4),
                "costmaps_in_window": len(mine),
                "ungated_in_window": n_ungated,
                **_reuse_of(mine),
                "healthy": not stale,
            }
            # one camera of a rig gone quiet while the others still update the costmap
            if stale and costmap_age is not None and costmap_age <= s.costmap_stale_s:
                findings.append(
                    (
                        "costmap_stale",
                        f"camera {cam}: last costmap {cam_age:.1f} s ago (limit {s.costmap_stale_s:g} s)",
                    )
                )
        findings.extend(service_findings)
        return {
            "status": "degraded" if findings else "ok",
            "robot_id": self.robot_id,
            "reasons": _unique(code for code, _ in findings),
            "problems": [text for _, text in findings],
            "services": services,
            "costmap_age_s": costmap_age,
            "fallback": fallback,
            "method": None if cm is None else cm.method,
            "gated": None if cm is None else cm.gated,
            "gated_share": gated_share,
            "costmaps_in_window": len(window),
            "ungated_in_window": len(ungated),
            **reuse,
            "gate_window_s": s.gate_window_s,
            "max_ungated_share": s.max_ungated_share,
            "max_reused_share": s.max_reused_share,
            "cameras": cameras,
        }

    def slowdown(self, now: float | None = None) -> dict[str, Any]:
        """Fusion's latest trigger (its fields as sent, ``known`` false before the first) and the
        effective slow-down: ``effective_active`` is the trigger's ``active`` OR a degraded health,
        ``effective_reasons`` the trigger's reason while it is active plus the health reasons."""
        t = time.monotonic() if now is None else now
        health = self.health(t)
        with self._lock:
            trig = self._slowdown
            trig_mono = self._slowdown_mono
            transitions = list(self._transitions)
        fusion_active = bool(trig is not None and trig.active)
        effective = {
            "effective_active": fusion_active or health["status"] != "ok",
            "effective_reasons": _unique(
                [*([trig.reason] if trig is not None and trig.active else []), *health["reasons"]]
            ),
            "health_status": health["status"],
        }
        if trig is None:
            return {"known": False, "active": None, "transitions": transitions, **effective}
        return {
            "known": True,
            "active": trig.active,
            "reason": trig.reason,
            "ratio": trig.ratio,
            "ungated_share": trig.ungated_share,
            "on_threshold": trig.on_threshold,
            "off_threshold": trig.off_threshold,
            "seq": trig.header.seq,
            "age_s": None if trig_mono is None else round(t - trig_mono, 3),
            "transitions": transitions,
            **effective,
        }

    def costmap(self) -> Costmap | None:
        with self._lock:
            return self._costmap

    def costmap_meta(self) -> dict[str, Any] | None:
        cm = self.costmap()
        if cm is None:
            return None
        rows, cols = cm.shape
        costs = cm.costs
        return {
            "seq": cm.header.seq,
            "stamp_ns": cm.header.stamp_ns,
            "frame_id": cm.frame_id,
            "resolution_m": cm.resolution_m,
            "origin_xy_m": list(cm.origin_xy_m),
            "rows": rows,
            "cols": cols,
            "method": cm.method,
            "gated": cm.gated,
            "robot_pose": None if cm.robot_pose is None else list(cm.robot_pose),
            "fallback": cm.fallback,
            "degraded": cm.degraded,
            "low_reliability_ratio": cm.low_reliability_ratio,
            "cells": {
                "unknown": int(np.count_nonzero(costs == NO_INFORMATION)),
                "lethal": int(np.count_nonzero(costs == LETHAL_OBSTACLE)),
                "inscribed": int(np.count_nonzero(costs == INSCRIBED_INFLATED_OBSTACLE)),
                "free": int(np.count_nonzero(costs == FREE_SPACE)),
            },
        }

    def reliability_preview(self) -> tuple[npt.NDArray[np.float32] | None, dict[str, Any]]:
        with self._lock:
            return self._reliability, dict(self._reliability_meta)

    def rgb_preview(self) -> npt.NDArray[np.uint8] | None:
        with self._lock:
            return self._rgb

    def counter_snapshot(self) -> tuple[dict[str, int], dict[str, dict[str, int]]]:
        """The monitor's message counters and, per service, the counters of its last heartbeat."""
        with self._lock:
            return dict(self.counters), {n: dict(s.heartbeat.counters) for n, s in self._heartbeats.items()}


class FleetState:
    """One ``MonitorState`` per watched robot (``settings.robot_ids``); the first is the default.

    Fleet health: ``ok`` only when every listed robot's pipeline is ``ok``; a robot that never spoke
    is not ok (it has no heartbeats and no costmap), so a typo in the list shows up as unhealthy.
    """

    def __init__(self, settings: MonitorSettings) -> None:
        self.settings = settings
        self.robots: dict[str, MonitorState] = {r: MonitorState(settings, r) for r in settings.robot_ids}
        self.default_id = settings.robot_ids[0]

    @classmethod
    def of(cls, state: MonitorState) -> FleetState:
        """A one-robot fleet around an existing state (the single-robot API of earlier callers)."""
        fleet = cls.__new__(cls)
        fleet.settings = state.settings
        fleet.robots = {state.robot_id: state}
        fleet.default_id = state.robot_id
        return fleet

    @property
    def default(self) -> MonitorState:
        return self.robots[self.default_id]

    def get(self, robot_id: str | None) -> MonitorState | None:
        """The state of ``robot_id`` (None: the default robot); None when it is not watched."""
        return self.default if robot_id is None else self.robots.get(robot_id)

    def summary(self, now: float | None = None) -> dict[str, dict[str, Any]]:
        """Per robot: healthy, stale (a watched service's heartbeat or the costmap is stale or missing),
        fallback, costmap age and the unhealthy services."""
        t = time.monotonic() if now is None else now
        out: dict[str, dict[str, Any]] = {}
        for rid, st in self.robots.items():
            h = st.health(t)
            age = h["costmap_age_s"]
            stale_services = [
                n
                for n, e in h["services"].items()
                if e["heartbeat_age_s"] is None or any("heartbeat stale" in p for p in e["problems"])
            ]
            out[rid] = {
                "healthy": h["status"] == "ok",
                "stale": bool(stale_services) or age is None or age > self.settings.costmap_stale_s,
                "stale_services": stale_services,
                "fallback": h["fallback"],
                "costmap_age_s": age,
                "unhealthy_services": [n for n, e in h["services"].items() if not e["healthy"]],
                "reasons": h["reasons"],
                "problems": h["problems"],
                "method": h["method"],
                "gated_share": h["gated_share"],
                "costmaps_in_window": h["costmaps_in_window"],
            }
        return out

    def health(self, now: float | None = None) -> dict[str, Any]:
        """The default robot's health body, with ``status`` over the whole fleet, ``robots`` (the
        summary) and ``unhealthy_robots``; ``reasons`` and ``problems`` cover every robot (another
        robot's problems prefixed with its id), so a 503 always says why."""
        t = time.monotonic() if now is None else now
        body = self.default.health(t)
        robots = self.summary(t)
        unhealthy = [r for r, e in robots.items() if not e["healthy"]]
        body["status"] = "degraded" if unhealthy else "ok"
        others = [r for r in unhealthy if r != self.default_id]
        body["reasons"] = _unique([*body["reasons"], *(c for r in others for c in robots[r]["reasons"])])
        body["problems"] = [*body["problems"], *(f"{r}: {p}" for r in others for p in robots[r]["problems"])]
        body["robots"] = robots
        body["unhealthy_robots"] = unhealthy
        return body


def _reuse_of(window: list[_Gate]) -> dict[str, Any]:
    """How many of ``window``'s costmaps were gated by their own reliability map and how many by a reused
    one, the reused share and the largest capture-time distance to a gating map (None: no map)."""
    offsets = [g.offset_ms for g in window if g.offset_ms is not None]
    reused = sum(1 for g in window if g.reused)
    return {
        "own_map_in_window": len(offsets) - reused,
        "reused_in_window": reused,
        "reused_share": None if not window else round(reused / len(window), 4),
        "max_reliability_offset_ms": None if not offsets else round(max(offsets), 3),
    }


def _unique(items: Iterable[str]) -> list[str]:
    """``items`` without repeats, first occurrence kept."""
    return list(dict.fromkeys(items))
