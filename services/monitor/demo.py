"""A monitor fed with synthetic messages, for screenshots and demos: no bus and no other services.

``python -m glareguard.services.monitor.demo --port 8099 --scenario ungated`` serves the real HTTP app over a
``FleetState`` that a thread feeds at 30 Hz with heartbeats (source, reliability, fusion: all ``ok``),
corridor costmaps with the robot's pose, reliability previews and fusion's slow-down trigger:

- ``ok``: every costmap fused by drm_rgf with its reliability map; the trigger is clear;
- ``ungated``: the overloaded host of the safety rule: 95 % of the costmaps fused without a
  DRM-Net map (``gated: false``, method validity_gating, phantom obstacles from glare), while fusion's
  trigger still says clear with ratio 1e-12; the monitor must say degraded and slow down.

``scripts/screenshot-dashboard`` uses it to take a headless-browser screenshot of the dashboard.
"""

from __future__ import annotations

import argparse
import math
import threading
import time

import numpy as np
import numpy.typing as npt

from glareguard.schemas.messages import Costmap, Header, Heartbeat, ReliabilityMap, SlowdownTrigger
from glareguard.services.monitor.settings import MonitorSettings
from glareguard.services.monitor.state import FleetState, MonitorState

RESOLUTION_M = 0.05
CELLS = 240  # 12 m x 12 m, fusion's default grid
ORIGIN = (-6.0, -6.0)
SCENARIOS = ("ok", "ungated")


def _walls() -> npt.NDArray[np.bool_]:
    """Obstacle cells of a corridor (walls at y = +-1.5 m) with a pillar and a doorway."""
    ys = ORIGIN[1] + (np.arange(CELLS) + 0.5) * RESOLUTION_M
    xs = ORIGIN[0] + (np.arange(CELLS) + 0.5) * RESOLUTION_M
    X, Y = np.meshgrid(xs, ys)  # row = y, col = x
    walls = (np.abs(np.abs(Y) - 1.5) < 0.05) & ~((X > 2.0) & (X < 3.0) & (Y > 0))  # a door on the left
    walls |= (X - 3.5) ** 2 + (Y + 0.6) ** 2 < 0.15**2  # a pillar
    return np.asarray(walls)


WALLS = _walls()


def costs_for(
    pose: tuple[float, float, float], phantoms: int, rng: np.random.Generator
) -> npt.NDArray[np.uint8]:
    """Nav2 costs around ``pose``: walls seen in a 86 deg x 4 m view (plus what lies behind the robot
    within 1.5 m), Nav2-like inflation, ``phantoms`` glare blobs in view (ungated fusion keeps them)."""
    from scipy.ndimage import distance_transform_edt

    ys = ORIGIN[1] + (np.arange(CELLS) + 0.5) * RESOLUTION_M
    xs = ORIGIN[0] + (np.arange(CELLS) + 0.5) * RESOLUTION_M
    X, Y = np.meshgrid(xs, ys)
    dx, dy = X - pose[0], Y - pose[1]
    dist = np.hypot(dx, dy)
    bearing = np.abs((np.arctan2(dy, dx) - pose[2] + math.pi) % (2 * math.pi) - math.pi)
    seen = ((bearing < math.radians(43)) & (dist < 4.0)) | (dist < 1.5)
    seen &= np.abs(Y) < 1.55  # nothing is seen through the walls
    lethal = WALLS & seen
    view = seen & (bearing < math.radians(40)) & (dist > 0.8) & (dist < 3.5) & ~lethal
    idx = np.flatnonzero(view)
    for c in rng.choice(idx, size=min(phantoms, idx.size), replace=False) if idx.size else []:
        r, k = divmod(int(c), CELLS)
        lethal[max(0, r - 1) : r + 2, max(0, k - 1) : k + 2] = True
    d = distance_transform_edt(~lethal) * RESOLUTION_M
    costs = np.full((CELLS, CELLS), 255, np.uint8)
    known = seen | (d < 0.6)
    ramp = np.where(d <= 0.2, 253, np.rint(252 * np.exp(-9.0 * (d - 0.2)))).astype(np.int64)
    costs[known] = np.clip(ramp[known], 0, 253).astype(np.uint8)
    costs[lethal] = 254
    return costs


def occupancy_of(costs: npt.NDArray[np.uint8]) -> npt.NDArray[np.int8]:
    occ = np.where(costs == 254, 100, np.where(costs == 255, -1, 0))
    return occ.astype(np.int8)


def pose_at(t: float) -> tuple[float, float, float]:
    """The robot drives up and down the corridor, weaving a little."""
    x = -3.0 + 4.0 * (0.5 - 0.5 * math.cos(0.25 * t))
    heading = 0.0 if math.sin(0.25 * t) >= 0 else math.pi
    return (x, 0.25 * math.sin(0.8 * t), heading + 0.3 * math.sin(0.8 * t))


class DemoFeeder:
    """Feeds every robot of ``fleet`` like a running pipeline would, at ``rate_hz``."""

    def __init__(self, fleet: FleetState, scenario: str = "ungated", rate_hz: float = 30.0) -> None:
        if scenario not in SCENARIOS:
            raise ValueError(f"scenario must be one of {SCENARIOS}, got {scenario!r}")
        self.fleet, self.scenario, self.rate_hz = fleet, scenario, rate_hz
        self.rng = np.random.default_rng(7)
        self.seq = 0
        self._costs: dict[str, tuple[float, bool, npt.NDArray[np.uint8]]] = {}
        self._last_beat = self._last_trigger = self._last_preview = -1e9
        self.t0: float | None = None  # the first step's time

    def step(self, now: float | None = None) -> None:
        t = time.monotonic() if now is None else now
        if self.t0 is None:
            self.t0 = t
        self.seq += 1
        for rid, state in self.fleet.robots.items():
            self._robot(rid, state, t)
        if t - self._last_beat >= 0.5:
            self._last_beat = t
        if t - self._last_trigger >= 1.0:
            self._last_trigger = t
        if t - self._last_preview >= 0.5:
            self._last_preview = t

    def _robot(self, rid: str, state: MonitorState, t: float) -> None:
        t0 = t if self.t0 is None else self.t0
        stamp = time.time_ns()
        header = Header(robot_id=rid, seq=self.seq, stamp_ns=stamp)
        if t - self._last_beat >= 0.5:
            for k, name in enumerate(state.settings.expected_services):
                hb = Heartbeat(
                    header=Header(robot_id=rid, seq=self.seq, stamp_ns=stamp),
                    service=name,
                    state="ok",
                    mode="drm_rgf" if name == "fusion" else "",
                    pid=1000 + k,
                    uptime_s=t - t0,
                    period_s=0.5,
                    counters={"frames_in": self.seq},
                )
                state.on_heartbeat(hb, now=t)
            state.set_alive(set(state.settings.expected_services))
        gated = self.scenario == "ok" or self.rng.random() < 0.05
        pose = pose_at(t - t0)
        cached = self._costs.get(rid)
        if cached is None or t - cached[0] >= 0.2 or cached[1] != gated:  # costs_for is slow: 5 Hz is plenty
            cached = (t, gated, costs_for(pose, 0 if gated else 6, self.rng))
            self._costs[rid] = cached
        costs = cached[2]
        timings = {
            "reliability.transport": 2.0 + self.rng.random(),
            "reliability.infer": 22.0 + 6 * self.rng.random(),
            "fusion.update": 2.5 + self.rng.random(),
        }
        cm = Costmap(
            header=header.model_copy(update={"timings_ms": timings}),
            frame_id="odom",
            resolution_m=RESOLUTION_M,
            origin_xy_m=ORIGIN,
            occupancy=occupancy_of(costs),
            costs=costs,
            method="drm_rgf" if gated else "validity_gating",
            gated=gated,
            robot_pose=pose,
            fallback=False,
            low_reliability_ratio=0.0,
            degraded=False,
        )
        e2e_ns = int((30.0 + 15.0 * self.rng.random()) * 1e6)
        state.on_costmap(cm, received_ns=stamp + e2e_ns, now=t)
        if t - self._last_trigger >= 1.0:
            trig = SlowdownTrigger(
                header=header,
                active=False,
                reason="clear",
                ratio=1e-12,
                ungated_share=0.0,  # what an unfixed fusion sends
                on_threshold=0.3,
                off_threshold=0.2,
            )
            state.on_slowdown(trig, now=t)
        if t - self._last_preview >= 0.5:
            h, w = 120, 212
            yy, xx = np.mgrid[0:h, 0:w]
            glare = np.exp(-(((xx - 140) / 30.0) ** 2 + ((yy - 50) / 20.0) ** 2))
            rel = np.clip(0.95 - 0.9 * glare - 0.1 * (yy / h), 0, 1).astype(np.float32)
            state.on_reliability(ReliabilityMap.quantise(header, rel, "drm_net", 0.3), stride=1)
            rgb = np.stack([60 + 120 * yy / h, 70 + 80 * xx / w, 90 + 0 * xx], axis=-1)
            rgb = np.clip(rgb + 160 * glare[..., None], 0, 255).astype(np.uint8)
            state.on_rgb(rgb, stride=1)

    def run(self, stop: threading.Event) -> None:
        period = 1.0 / self.rate_hz
        while not stop.is_set():
            start = time.monotonic()
            self.step(start)
            stop.wait(max(0.0, period - (time.monotonic() - start)))


def main(argv: list[str] | None = None) -> None:
    import uvicorn

    from glareguard.services.monitor.app import create_app

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=8099)
    ap.add_argument("--scenario", choices=SCENARIOS, default="ungated")
    ap.add_argument("--robot", default="robot1")
    ap.add_argument("--rate", type=float, default=30.0, help="costmaps per second")
    args = ap.parse_args(argv)
    fleet = FleetState(MonitorSettings(robot_id=args.robot, port=args.port))
    feeder = DemoFeeder(fleet, args.scenario, args.rate)
    stop = threading.Event()
    thread = threading.Thread(target=feeder.run, args=(stop,), name="demo-feeder", daemon=True)
    thread.start()
    try:
        uvicorn.run(create_app(fleet, stop.is_set), host=args.host, port=args.port, log_level="warning")
    finally:
        stop.set()
        thread.join(timeout=2.0)


if __name__ == "__main__":
    main()
