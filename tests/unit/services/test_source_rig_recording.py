"""The source's recording kind plays a rig recording: each camera's frames with its id and camera
model, in timestamp order, paced by the timestamps; a single-camera folder plays as before."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
import pytest

from glareguard.bus import MemoryTransport
from glareguard.errors import RecordingError
from glareguard.schemas import codec, keys
from glareguard.schemas.messages import RgbdFrame
from glareguard.services.source.frames import RecordingProvider, RigRecordingProvider, make_provider
from glareguard.services.source.node import SourceNode
from glareguard.services.source.settings import SourceSettings
from tests.unit.recording.test_rig import K_FRONT, K_LEFT, write_two_camera_rig
from tests.unit.services.fakes import RID


def _settings(path: Path, **recording: object) -> SourceSettings:
    return SourceSettings.model_validate(
        {"robot_id": RID, "kind": "recording", "recording": {"path": str(path), **recording}}
    )


def test_rig_recording_plays_every_camera_with_its_id_and_camera_model(tmp_path: Path) -> None:
    path = write_two_camera_rig(tmp_path / "rig")
    provider = make_provider(_settings(path))
    assert isinstance(provider, RigRecordingProvider)
    bus = MemoryTransport()
    out = bus.subscribe(keys.rgbd(RID), capacity=100)
    node = SourceNode(_settings(path), bus, provider)
    t0 = time.monotonic()
    assert node.run(threading.Event()) == 6
    elapsed = time.monotonic() - t0
    msgs = [codec.decode(s.payload, RgbdFrame) for s in out.drain()]
    assert [(m.camera_id, m.header.seq) for m in msgs] == [
        ("front", 0),
        ("left", 0),
        ("front", 1),
        ("left", 1),
        ("front", 2),
        ("left", 2),
    ]
    for m in msgs:
        assert m.intrinsics() == (K_FRONT if m.camera_id == "front" else K_LEFT)
    assert np.allclose(msgs[1].depth_m(), 2.0)
    assert np.asarray(msgs[5].T_world_camera)[0, 3] == pytest.approx(12.0)
    assert 0.08 <= elapsed < 0.5  # paced by the recording: 0.09 s from first to last frame
    node.close()


def test_rig_recording_loops_with_advancing_media_time(tmp_path: Path) -> None:
    path = write_two_camera_rig(tmp_path / "rig")
    provider = make_provider(_settings(path, loop=True))
    got = [provider.next() for _ in range(8)]
    assert all(f is not None for f in got)
    times = [f.media_time_s for f in got if f is not None]
    assert times == sorted(times) and times[6] is not None and times[6] > 0.09
    assert [f.camera_id for f in got if f is not None][6:] == ["front", "left"]


def test_a_single_camera_folder_still_plays_as_one_camera(tmp_path: Path) -> None:
    path = write_two_camera_rig(tmp_path / "rig")
    provider = make_provider(_settings(path / "left"))
    assert isinstance(provider, RecordingProvider) and provider.intrinsics == K_LEFT
    f = provider.next()
    assert f is not None and f.camera_id == "front" and f.intrinsics is None


def test_a_rig_naming_a_missing_camera_folder_fails_at_start(tmp_path: Path) -> None:
    path = write_two_camera_rig(tmp_path / "rig")
    (path / "rig.yaml").write_text("cameras: [front, rear]\n")
    with pytest.raises(RecordingError, match="no folder"):
        make_provider(_settings(path))
