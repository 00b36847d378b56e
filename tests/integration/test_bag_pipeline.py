"""A bag written by `rosbags` (not by our code) replays through every service to costmaps."""

from __future__ import annotations

from pathlib import Path

import pytest

from glareguard.bus import BusSettings
from glareguard.bus.zenoh_transport import ZenohTransport
from glareguard.launch.supervisor import Supervisor, UpOptions
from glareguard.schemas import codec, keys
from glareguard.schemas.messages import Costmap
from glareguard.services.source.replay import source_kind
from tests.integration import _rosbag_factory as bags
from tests.integration.conftest import free_port, wait_for

RID = "bagtest"


@pytest.mark.slow
@pytest.mark.timeout(180)
@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_rosbags_bag_replays_through_the_pipeline(tmp_path: Path, model_path: Path, storage: str) -> None:
    bag = bags.write_bag(tmp_path / "bag", storage=storage, frames=6)
    assert source_kind(bag) == "bag"
    router = f"tcp/127.0.0.1:{free_port()}"
    opts = UpOptions(
        robot_id=RID,
        router=router,
        monitor_port=free_port(),
        log_dir=tmp_path / "logs",
        overrides={
            "source": ["kind=bag", f"recording.path={bag}", "recording.loop=true"],
            "reliability": [f"model_path={model_path}"],
        },
    )
    with Supervisor(opts), ZenohTransport(BusSettings(mode="peer", connect=[router])) as bus:
        sub = bus.subscribe(keys.costmap(RID), capacity=64)

        def drm_costmap() -> Costmap | None:
            sample = sub.recv(timeout_s=0.5)
            if sample is None:
                return None
            cm = codec.decode(sample.payload, Costmap)
            return cm if cm.method == "drm_rgf" and not cm.fallback else None

        first = wait_for(drm_costmap, 120.0, "a drm_rgf costmap fused from the bag's frames")
        second = wait_for(drm_costmap, 30.0, "a second costmap (the bag loops)")
    assert first.header.robot_id == RID
    assert second.header.seq > first.header.seq
    # the bag's depth reached the map: cells in front of the camera are observed (not 255 unknown).
    # Whether the wall is marked lethal depends on DRM-Net's R for these tiny synthetic frames (Eq. 3
    # settles a cell at R), so that is left to the fusion unit tests.
    assert int((second.costs != 255).sum()) > 0
