"""Source-service providers replaying a rosbags-written bag and a glareguard MCAP recording."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from glareguard.bus import MemoryTransport
from glareguard.camera import Intrinsics
from glareguard.errors import RecordingError
from glareguard.interop.foxglove_view import FoxgloveView
from glareguard.schemas import codec, keys
from glareguard.schemas.messages import Header, RgbdFrame
from glareguard.services.relay.node import BusRelay
from glareguard.services.source.replay import (
    BagProvider,
    McapReplayProvider,
    has_bus_messages,
    is_bag,
    source_kind,
)
from tests.integration import _rosbag_factory as f


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_bag_provider_replays_with_poses_and_loops(tmp_path: Path, storage: str) -> None:
    bag = f.write_bag(tmp_path / "bag", storage=storage, frames=3)
    assert is_bag(bag) and not is_bag(tmp_path) and source_kind(bag) == "bag"
    if storage == "mcap":
        assert source_kind(f.plain_mcap(bag, tmp_path / "plain.mcap")) == "bag"
    with pytest.raises(RecordingError, match="neither a TUM recording"):
        source_kind(tmp_path)
    provider = BagProvider(bag, loop=True)
    assert provider.intrinsics == Intrinsics(
        width=32, height=24, fx=20, fy=20, cx=15.5, cy=11.5, depth_scale=1000
    )
    frames = [provider.next() for _ in range(4)]
    provider.close()
    assert all(fr is not None for fr in frames)
    times = [fr.media_time_s for fr in frames if fr is not None]
    assert times == pytest.approx([1.0, 1.1, 1.2, 1.3])  # the loop continues the clock
    first = frames[0]
    assert first is not None and first.rgb is not None
    assert np.allclose(first.T_world_camera, f.camera_pose(1_000_000_000))
    assert np.abs(first.depth_m - f.depth_m(1_000_000_000)).max() <= 0.0005
    once = BagProvider(bag)
    assert [once.next() is None for _ in range(4)] == [False, False, False, True]


def test_mcap_replay_of_a_recorded_run(tmp_path: Path) -> None:
    k = Intrinsics(width=8, height=6, fx=5, fy=5, cx=3.5, cy=2.5, depth_scale=1000)
    k_left = Intrinsics(width=8, height=6, fx=4, fy=4, cx=3.5, cy=2.5, depth_scale=1000)
    bus = MemoryTransport()
    path = tmp_path / "run.mcap"
    sent = []
    with FoxgloveView(serve=False, mcap_path=path) as rec:
        relay = BusRelay(bus, "r1", record=rec)
        for seq in range(3):
            pose = np.eye(4)
            pose[0, 3] = seq
            depth = np.full((6, 8), 1.0 + seq, np.float32)
            # the last frame is a second camera of the rig, with its own model
            cam, kk = ("front", k) if seq < 2 else ("left", k_left)
            msg = RgbdFrame.from_metres(
                Header(robot_id="r1", seq=seq, stamp_ns=(seq + 1) * 10**9), kk, depth, pose, camera_id=cam
            )
            sent.append(msg)
            bus.publisher(keys.rgbd("r1")).put(codec.encode(msg))
        bus.publisher(keys.rgbd("other")).put(codec.encode(sent[0]))  # another robot: not recorded
        assert relay.pump() == 3
        relay.close()
    assert has_bus_messages(path) and source_kind(path) == "mcap"
    provider = McapReplayProvider(path, robot_id="r1")
    assert provider.intrinsics == k
    got = [provider.next() for _ in range(4)]
    provider.close()
    assert got[3] is None
    for msg, fr in zip(sent, got[:3], strict=True):
        assert fr is not None
        assert np.array_equal(fr.depth_m, msg.depth_m()) and np.array_equal(
            fr.T_world_camera, msg.T_world_camera
        )
        assert fr.media_time_s == msg.header.stamp_ns / 1e9
        assert fr.camera_id == msg.camera_id and fr.intrinsics == msg.intrinsics()
        assert fr.depth_units is not None and np.array_equal(fr.depth_units, msg.depth)
    with pytest.raises(RecordingError, match="no RgbdFrame messages of robot 'nobody'"):
        McapReplayProvider(path, robot_id="nobody")
