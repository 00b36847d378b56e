"""A simulated rig: each camera of the source has its own seq and mount, an instant's frames share a
period, and `glareguard up --cameras N` sets the rig and the reliability buffer."""

from __future__ import annotations

import math
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from glareguard.bus import MemoryTransport
from glareguard.schemas import codec, keys
from glareguard.schemas.messages import RgbdFrame
from glareguard.services.source.frames import SimProvider, SourceFrame
from glareguard.services.source.node import SourceNode
from glareguard.services.source.settings import SimSourceSettings, SourceSettings
from tests.unit.services.fakes import RID, K


class Rig:
    intrinsics = K
    cameras_per_instant = 3

    def __init__(self) -> None:
        self.i = 0

    def next(self) -> SourceFrame | None:
        cam = ("front", "left", "right")[self.i % 3]
        self.i += 1
        return SourceFrame(np.full(K.shape, 1.0, np.float32), np.eye(4), None, camera_id=cam)

    def close(self) -> None:
        pass


def test_each_camera_counts_its_own_seq_and_an_instant_shares_one_period() -> None:
    bus = MemoryTransport()
    out = bus.subscribe(keys.rgbd(RID), capacity=100)
    node = SourceNode(
        SourceSettings(robot_id=RID, rate_hz=50.0, max_frames=12, include_rgb=False), bus, Rig()
    )
    t0 = time.monotonic()
    assert node.run(threading.Event()) == 12
    elapsed = time.monotonic() - t0
    frames = [codec.decode(s.payload, RgbdFrame) for s in out.drain()]
    assert [(f.camera_id, f.header.seq) for f in frames[:6]] == [
        ("front", 0),
        ("left", 0),
        ("right", 0),
        ("front", 1),
        ("left", 1),
        ("right", 1),
    ]
    assert [f.header.seq for f in frames if f.camera_id == "right"] == [0, 1, 2, 3]
    # 4 instants at 50 Hz: 3 periods of 20 ms (12 frames at one period each would take 220 ms)
    assert 0.055 <= elapsed < 0.2
    assert node.base.counters["late_frames"] == 0


def test_the_standard_rig_and_a_rig_of_your_own() -> None:
    assert [c.id for c in SimSourceSettings().rig()] == ["front"]
    assert [c.id for c in SimSourceSettings(rig_cameras=3).rig()] == ["front", "left", "right"]
    own = SimSourceSettings(cameras=[{"id": "up", "yaw_deg": 45.0}], rig_cameras=4)  # type: ignore[list-item]
    assert [c.id for c in own.rig()] == ["up"]
    with pytest.raises(ValueError):
        SimSourceSettings(rig_cameras=5)


def test_sim_rig_renders_every_camera_from_its_mount() -> None:
    cfg = SimSourceSettings(rig_cameras=3, prerender_frames=2)
    rig = SimProvider(cfg, 30.0)
    one = SimProvider(SimSourceSettings(prerender_frames=2), 30.0)
    frames = [rig.next() for _ in range(6)]
    assert [f.camera_id for f in frames if f is not None] == ["front", "left", "right"] * 2
    # the rig's front camera is the single camera, frame for frame (glare artifacts included)
    for rig_front in (frames[0], frames[3]):
        front = one.next()
        assert front is not None and rig_front is not None
        assert np.array_equal(rig_front.T_world_camera, front.T_world_camera)
        assert np.array_equal(rig_front.depth_m, front.depth_m) and np.array_equal(rig_front.rgb, front.rgb)
    x, y, yaw = (float(v) for v in rig.trajectory.poses[0])
    for f, side, turn in ((frames[1], 1.0, 90.0), (frames[2], -1.0, -90.0)):
        assert f is not None
        t = f.T_world_camera
        # 0.15 m to the base's left (right) and looking that way
        assert t[0, 3] == pytest.approx(x - side * 0.15 * math.sin(yaw), abs=1e-9)
        assert t[1, 3] == pytest.approx(y + side * 0.15 * math.cos(yaw), abs=1e-9)
        heading = math.atan2(t[1, 2], t[0, 2])
        assert math.cos(heading - (yaw + math.radians(turn))) == pytest.approx(1.0, abs=1e-9)


def test_up_cameras_sets_the_rig_and_one_reliability_slot_per_camera() -> None:
    from glareguard.launch.supervisor import Supervisor, UpOptions

    sup = Supervisor(UpOptions(cameras=3))
    assert "sim.rig_cameras=3" in sup.sets("source")
    assert "frame_buffer=3" in sup.sets("reliability")
    assert "model=drm_net_fast" in sup.sets("reliability")  # a rig runs the cheaper input
    assert "fusion.panes.enabled=false" in sup.sets("fusion")  # and no pane completion
    single = Supervisor(UpOptions())
    assert not any("panes" in s for s in single.sets("fusion"))
    assert not any("rig_cameras" in s for s in single.sets("source"))
    assert not any("frame_buffer" in s or s.startswith("model=") for s in single.sets("reliability"))
    # the user's --set comes after, so it wins
    own = Supervisor(UpOptions(cameras=2, overrides={"reliability": ["model=drm_net"]}))
    assert own.sets("reliability")[-1] == "model=drm_net"
    # the rig's choices are deploy/multicam.yaml's: without a config folder there are none
    bare = Supervisor(UpOptions(cameras=3, config_dir=None))
    assert "frame_buffer=3" in bare.sets("reliability")
    assert not any(s.startswith("model=") for s in bare.sets("reliability"))


def test_rig_profile_flattens_to_overrides_the_settings_loader_reads_back(tmp_path: Path) -> None:
    from glareguard.launch.service import load_service_settings
    from glareguard.launch.supervisor import rig_overrides

    f = tmp_path / "rig.yaml"
    f.write_text(
        "reliability: {model: drm_net_fast, frame_stride: 2}\n"
        "fusion:\n  fusion:\n    panes: {enabled: false}\n    rgf: {tau_r: 0.4}\n"
    )
    sets = rig_overrides(f)
    assert sets == {
        "reliability": ["model=drm_net_fast", "frame_stride=2"],
        "fusion": ["fusion.panes.enabled=false", "fusion.rgf.tau_r=0.4"],
    }
    rel = load_service_settings("reliability", None, sets["reliability"], {})
    fus = load_service_settings("fusion", None, sets["fusion"], {})
    assert (rel.model, rel.frame_stride) == ("drm_net_fast", 2)
    assert (fus.fusion.panes.enabled, fus.fusion.rgf.tau_r) == (False, 0.4)
    assert rig_overrides(tmp_path / "missing.yaml") == {}


@pytest.mark.parametrize(
    ("text", "match"),
    [("sauce: {model: x}\n", "not a service"), ("fusion: 3\n", "must map"), ("- a\n", "mapping")],
)
def test_a_bad_rig_profile_is_refused_in_one_line(tmp_path: Path, text: str, match: str) -> None:
    from glareguard.errors import ConfigError
    from glareguard.launch.supervisor import rig_overrides

    f = tmp_path / "rig.yaml"
    f.write_text(text)
    with pytest.raises(ConfigError, match=match):
        rig_overrides(f)


def test_prerendered_sim_frames_are_quantised_once_and_publish_the_same_depth() -> None:
    """The cache holds each frame's uint16 depth; what goes on the wire is what from_metres would send."""
    from glareguard.schemas.messages import Header, quantise_depth

    cfg = SimSourceSettings(prerender_frames=2, rig_cameras=2)
    provider = SimProvider(cfg, 30.0)
    bus = MemoryTransport()
    out = bus.subscribe(keys.rgbd(RID), capacity=10)
    node = SourceNode(SourceSettings(robot_id=RID, kind="sim", sim=cfg), bus, provider)
    for _ in range(4):
        frame = provider.next()
        assert frame is not None and frame.depth_units is not None
        assert np.array_equal(
            frame.depth_units, quantise_depth(frame.depth_m, provider.intrinsics.depth_scale)
        )
        node.publish(frame)
        sent = codec.decode(out.recv(0.0).payload, RgbdFrame)  # type: ignore[union-attr]
        want = RgbdFrame.from_metres(
            Header(robot_id=RID, seq=0, stamp_ns=0), provider.intrinsics, frame.depth_m, frame.T_world_camera
        )
        assert sent.camera_id == frame.camera_id and np.array_equal(sent.depth, want.depth)
    node.close()


def test_a_frame_with_its_own_camera_model_is_published_with_it() -> None:
    from glareguard.camera import Intrinsics

    k_left = Intrinsics(width=K.width, height=K.height, fx=K.fx * 0.5, fy=K.fy * 0.5, cx=K.cx, cy=K.cy)
    bus = MemoryTransport()
    out = bus.subscribe(keys.rgbd(RID), capacity=10)
    node = SourceNode(SourceSettings(robot_id=RID, kind="sim"), bus, Rig())
    depth = np.full(K.shape, 1.0, np.float32)
    node.publish(SourceFrame(depth, np.eye(4), None, camera_id="front"))
    node.publish(SourceFrame(depth, np.eye(4), None, camera_id="left", intrinsics=k_left))
    sent = [codec.decode(s.payload, RgbdFrame) for s in out.drain()]  # type: ignore[attr-defined]
    assert [(m.camera_id, m.intrinsics()) for m in sent] == [("front", K), ("left", k_left)]
    node.close()
