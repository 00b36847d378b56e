"""``glareguard import``: bags written by ``rosbags`` -> TUM recording -> fusion -> costmap on ROS."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image

from glareguard.errors import RecordingError
from glareguard.interop.bags import BagReader, import_bag, plan_import
from tests.integration import _rosbag_factory as f


def _read_tum(out: Path) -> tuple[list[str], list[str], np.ndarray]:
    rgb = [ln.split() for ln in (out / "rgb.txt").read_text().splitlines() if not ln.startswith("#")]
    depth = [ln.split() for ln in (out / "depth.txt").read_text().splitlines() if not ln.startswith("#")]
    gt = np.array(
        [
            [float(v) for v in ln.split()]
            for ln in (out / "groundtruth.txt").read_text().splitlines()
            if not ln.startswith("#")
        ]
    )
    assert [r[0] for r in rgb] == [d[0] for d in depth] == [f"{t:.6f}" for t in gt[:, 0]]
    return [r[1] for r in rgb], [d[1] for d in depth], gt


@pytest.mark.parametrize(("storage", "encoding"), [("sqlite3", "16UC1"), ("mcap", "32FC1")])
def test_import_rosbag2(tmp_path: Path, storage: str, encoding: str) -> None:
    bag = f.write_bag(tmp_path / "bag", storage=storage, depth_encoding=encoding, nan_holes=True)
    summary = import_bag(bag, tmp_path / "out")
    assert summary.frames == 6 and summary.world_frame == "odom" and summary.camera_frame == f.CAMERA_FRAME
    rgb_files, depth_files, gt = _read_tum(tmp_path / "out")
    for i, (rname, dname) in enumerate(zip(rgb_files, depth_files, strict=True)):
        stamp = 1_000_000_000 + i * 100_000_000
        assert gt[i, 0] == pytest.approx(stamp / 1e9)
        rgb = np.asarray(Image.open(tmp_path / "out" / rname))
        assert np.array_equal(rgb, f.rgb(stamp))  # bgr8 in the bag -> RGB on disk
        depth = np.asarray(Image.open(tmp_path / "out" / dname))
        assert depth.dtype == np.uint16
        expected_mm = np.round(f.depth_m(stamp) * 1000)
        assert np.all(depth[:2] == 0)  # NaN rows -> no measurement
        assert np.abs(depth[2:].astype(np.int64) - expected_mm[2:]).max() <= 1
        # Pose: base_link at x = 0.5 m/s * t, camera 0.1 m ahead and 0.5 m up, optical rotation.
        assert gt[i, 1:4] == pytest.approx([0.5 * stamp / 1e9 + 0.1, 0.0, 0.5], abs=1e-6)
        assert gt[i, 4:] == pytest.approx([-0.5, 0.5, -0.5, 0.5], abs=1e-6)
    cam = yaml.safe_load((tmp_path / "out" / "camera.yaml").read_text())
    assert cam["camera_matrix"]["data"] == [20.0, 0.0, 15.5, 0.0, 20.0, 11.5, 0.0, 0.0, 1.0]
    assert (cam["image_width"], cam["image_height"], cam["depth_scale"]) == (32, 24, 1000.0)


def test_bag_without_message_definitions(tmp_path: Path) -> None:
    """Humble's sqlite3 bags carry no message definitions: the standard types still decode."""
    import sqlite3

    bag = f.write_bag(tmp_path / "bag", frames=2)
    with sqlite3.connect(bag / "bag.db3") as db:
        db.execute("DELETE FROM message_definitions")
    assert import_bag(bag, tmp_path / "out").frames == 2


def test_plain_mcap_file(tmp_path: Path) -> None:
    bag = f.write_bag(tmp_path / "bag", storage="mcap")
    plain = f.plain_mcap(bag, tmp_path / "plain.mcap")
    summary = import_bag(plain, tmp_path / "out")
    assert summary.frames == 6
    _, _, gt = _read_tum(tmp_path / "out")
    assert gt[-1, 1] == pytest.approx(0.5 * 1.5 + 0.1)


def test_tf_is_interpolated_between_samples(tmp_path: Path) -> None:
    bag = f.write_bag(tmp_path / "bag", frames=3)
    _, plan = plan_import(bag)
    mid = plan.tf.lookup("odom", f.CAMERA_FRAME, 1_050_000_000)
    assert mid[:3, 3] == pytest.approx([0.5 * 1.05 + 0.1, 0.0, 0.5])
    with pytest.raises(RecordingError, match="missing TF"):
        plan.tf.lookup("odom", f.CAMERA_FRAME, 5_000_000_000)


def test_missing_tf(tmp_path: Path) -> None:
    bag = f.write_bag(tmp_path / "none", with_tf=False, with_static_tf=False)
    with pytest.raises(RecordingError, match="no /tf or /tf_static"):
        import_bag(bag, tmp_path / "out1")
    bag = f.write_bag(tmp_path / "nostatic", with_static_tf=False)
    with pytest.raises(
        RecordingError, match="camera frame 'camera_depth_optical_frame' is not in the TF tree"
    ):
        import_bag(bag, tmp_path / "out2")
    bag = f.write_bag(tmp_path / "world", frames=2)
    with pytest.raises(RecordingError, match="no transform chain from 'map'"):
        import_bag(bag, tmp_path / "out3", world_frame="map")
    assert not (tmp_path / "out3").exists()  # fails before writing anything


def test_unsynchronised_streams(tmp_path: Path) -> None:
    bag = f.write_bag(tmp_path / "bag", color_offset_ns=50_000_000)
    with pytest.raises(RecordingError, match=r"unsynchronised streams: only 0 of 6 .*worst gap 50 ms"):
        import_bag(bag, tmp_path / "out")
    summary = import_bag(bag, tmp_path / "out", sync_tolerance_s=0.06)
    assert summary.frames == 6


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (
            {"depth_encoding": "rgb8"},
            "depth topic /camera/aligned_depth_to_color/image_raw has encoding 'rgb8'",
        ),
        ({"color_encoding": "yuv422"}, "colour topic /camera/color/image_raw has encoding 'yuv422'"),
    ],
)
def test_wrong_encodings(tmp_path: Path, kwargs: dict[str, str], match: str) -> None:
    bag = f.write_bag(tmp_path / "bag", frames=2, **kwargs)  # type: ignore[arg-type]
    with pytest.raises(RecordingError, match=match):
        import_bag(bag, tmp_path / "out")


def test_bad_paths_and_topics(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match="does not exist"):
        BagReader(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(RecordingError, match="without metadata.yaml"):
        BagReader(tmp_path / "empty")
    (tmp_path / "x.db3").write_bytes(b"")
    with pytest.raises(RecordingError, match="not .mcap"):
        BagReader(tmp_path / "x.db3")
    (tmp_path / "junk.mcap").write_bytes(b"not an mcap file")
    with pytest.raises(RecordingError, match="cannot read MCAP"):
        BagReader(tmp_path / "junk.mcap")
    bag = f.write_bag(tmp_path / "bag", frames=2)
    with pytest.raises(RecordingError, match="depth topic '/nope' is not in the bag"):
        import_bag(bag, tmp_path / "out", depth_topic="/nope")
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("x")
    with pytest.raises(RecordingError, match="not empty"):
        import_bag(bag, tmp_path / "full")


def test_bag_replays_through_fusion_to_a_ros_costmap(tmp_path: Path) -> None:
    """Bag -> import -> recording reader -> CostmapEngine -> OccupancyGrid CDR: the wall is lethal."""
    from glareguard.recording import read_recording
    from glareguard.ros import messages as m
    from glareguard.services.fusion.engine import CostmapEngine
    from glareguard.services.fusion.settings import FusionSettings

    bag = f.write_bag(tmp_path / "bag", storage="mcap", frames=8)
    import_bag(bag, tmp_path / "rec")
    rec = read_recording(tmp_path / "rec")
    assert len(rec) == 8 and rec.has_poses
    engine = CostmapEngine(FusionSettings(), rec.intrinsics, method="validity_gating", backend="numpy")
    snap = None
    for frame in rec:
        assert frame.T_world_camera is not None
        snap = engine.update(frame.depth_m, frame.T_world_camera)
    assert snap is not None and snap.frame_index == 8
    grid = m.decode_occupancy_grid(
        m.encode_occupancy_grid(
            m.occupancy_grid_from_costmap(snap.costs, snap.resolution_m, snap.origin_xy_m, "odom", 0)
        )
    )
    res = grid.info.resolution
    ox, oy = grid.info.origin.position[:2]

    def cell(x: float, y: float) -> int:
        return int(grid.data[int((y - oy) / res), int((x - ox) / res)])

    assert cell(f.WALL_X_M + 0.01, 0.0) == 100  # lethal wall cell
    assert cell(1.2, 0.0) == 0  # floor between camera and wall, beyond the 0.55 m inflation: free
    assert cell(-3.0, 0.0) == -1  # behind the camera: never seen


def test_ambiguous_topics_ask_for_a_name(tmp_path: Path) -> None:
    from rosbags.rosbag2 import Writer

    bag = tmp_path / "two_depths"
    with Writer(bag, version=9) as w:
        for topic in (
            "/cam/depth/image_rect_raw",
            "/cam/aligned_depth_to_color/image_raw",
            "/cam/color/image_raw",
        ):
            w.add_connection(topic, "sensor_msgs/msg/Image", typestore=f.TS)
    with pytest.raises(RecordingError, match="cannot tell which topic is the depth stream.*--depth-topic"):
        import_bag(bag, tmp_path / "out")
