"""The relay's SpeedLimit watchdog end to end: real RosBridge (rmw_zenoh keys, CDR) received by a
rmw_zenoh-rule checker, a short deadline and the real clock. Fusion stops talking: the robot gets the
slow-down SpeedLimit; fusion speaks again: the limit is lifted."""

from __future__ import annotations

import threading
import time

from glareguard.bus import MemoryTransport
from glareguard.ros import messages as m
from glareguard.ros.bridge import SPEED_LIMIT, RmwTopicChecker, RosBridge, open_session, zenoh_config
from glareguard.ros.settings import RosSettings
from glareguard.schemas import codec, keys
from glareguard.services.relay.node import BusRelay
from tests.integration.conftest import free_port, wait_for
from tests.integration.test_ros_relay import ROBOT, _costmap, _slowdown


def test_speed_limit_slows_down_when_fusion_goes_silent() -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    bus = MemoryTransport()
    stop = threading.Event()
    with RosBridge(RosSettings(enabled=True, connect=[], listen=[endpoint])) as ros:
        relay = BusRelay(bus, ROBOT, ros=ros, stale_after_s=0.4)
        session = open_session(zenoh_config("peer", connect=[endpoint]))
        runner = threading.Thread(target=relay.run, args=(stop,), daemon=True)
        try:
            limits = RmwTopicChecker(session, 0, "/speed_limit", SPEED_LIMIT, m.decode_speed_limit)
            runner.start()

            def speak(seq: int) -> None:
                bus.publisher(keys.costmap(ROBOT)).put(codec.encode(_costmap(seq)))
                bus.publisher(keys.slowdown(ROBOT)).put(codec.encode(_slowdown(seq, False)))

            def last_limit() -> float | None:
                got = limits.received
                return got[-1].message.speed_limit if got else None

            seq = [0]

            def clear_and_speaking() -> bool:
                # fusion keeps talking until the ROS side sees the clear limit: a slow start on a
                # loaded host must not read as the silence this test makes next
                seq[0] += 1
                speak(seq[0])
                return last_limit() == 0.0 and not relay.watchdog_stale

            wait_for(clear_and_speaking, 10.0, "SpeedLimit 0 (no limit) while fusion is clear", poll_s=0.1)
            trips_before = relay.watchdog_trips
            t_silent = time.monotonic()
            wait_for(lambda: last_limit() == 30.0, 5.0, "the watchdog's slow-down SpeedLimit")
            tripped_after = time.monotonic() - t_silent
            assert relay.watchdog_stale and relay.watchdog_trips - trips_before == 1
            assert tripped_after >= 0.4  # not before the deadline
            speak(seq[0] + 1)
            wait_for(lambda: last_limit() == 0.0, 5.0, "the limit lifted once fusion is back")
            assert relay.watchdog_stale == []
        finally:
            stop.set()
            runner.join(timeout=5.0)
            relay.close()
            session.close()  # type: ignore[no-untyped-call]
