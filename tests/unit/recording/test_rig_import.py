"""``glareguard import --camera ID=DEPTH ...``: a two-camera bag (written by ``rosbags``) -> rig recording."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rosbags")
pytest.importorskip("mcap")

from glareguard.errors import RecordingError
from glareguard.interop.bags import CameraTopics, import_rig, parse_camera_spec
from glareguard.recording import read_rig

# (id, width, height, fx, offset of the optical frame from base_link along y)
CAMS = (("front", 16, 12, 10.0, 0.0), ("left", 12, 8, 7.0, 0.2))
Q_OPT = (-0.5, 0.5, -0.5, 0.5)  # optical axes in base_link (z forward)


def _write_bag(path: Path, frames: int = 3) -> Path:
    from rosbags.rosbag2 import StoragePlugin, Writer

    from tests.integration._rosbag_factory import TS, _header, _image, _tf

    img_t, info_t, tf_t = "sensor_msgs/msg/Image", "sensor_msgs/msg/CameraInfo", "tf2_msgs/msg/TFMessage"

    def info(stamp: int, frame: str, w: int, h: int, fx: float) -> Any:
        roi = TS.types["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        )
        return TS.types[info_t](
            header=_header(stamp, frame),
            height=h,
            width=w,
            distortion_model="plumb_bob",
            d=np.zeros(5),
            k=np.array([fx, 0, w / 2, 0, fx, h / 2, 0, 0, 1], dtype=np.float64),
            r=np.eye(3).reshape(-1),
            p=np.array([fx, 0, w / 2, 0, 0, fx, h / 2, 0, 0, 0, 1, 0], dtype=np.float64),
            binning_x=0,
            binning_y=0,
            roi=roi,
        )

    with Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3) as w:
        conns = {
            cid: (
                w.add_connection(f"/{cid}/camera/aligned_depth_to_color/image_raw", img_t, typestore=TS),
                w.add_connection(f"/{cid}/camera/aligned_depth_to_color/camera_info", info_t, typestore=TS),
                w.add_connection(f"/{cid}/camera/color/image_raw", img_t, typestore=TS),
            )
            for cid, *_ in CAMS
        }
        c_tf = w.add_connection("/tf", tf_t, typestore=TS)
        c_static = w.add_connection("/tf_static", tf_t, typestore=TS)
        t0 = 1_000_000_000
        for cid, _, _, _, y in CAMS:
            msg = _tf(0, "base_link", f"{cid}_optical", (0.0, y, 0.3), Q_OPT)
            w.write(c_static, t0, TS.serialize_cdr(msg, tf_t))
        for i in range(frames):
            s = t0 + i * 100_000_000
            w.write(
                c_tf, s, TS.serialize_cdr(_tf(s, "odom", "base_link", (0.5 * i, 0, 0), (0, 0, 0, 1)), tf_t)
            )
            for k, (cid, wd, ht, fx, _) in enumerate(CAMS):
                cs = s + k * 10_000_000  # the left camera 10 ms after the front one
                d_c, i_c, c_c = conns[cid]
                depth = np.full((ht, wd), 1000 * (k + 1) + i, np.uint16)
                w.write(d_c, cs, TS.serialize_cdr(_image(cs, f"{cid}_optical", depth, "16UC1"), img_t))
                w.write(i_c, cs, TS.serialize_cdr(info(cs, f"{cid}_optical", wd, ht, fx), info_t))
                rgb = np.full((ht, wd, 3), 40 * k, np.uint8)
                w.write(c_c, cs, TS.serialize_cdr(_image(cs, f"{cid}_optical", rgb, "rgb8"), img_t))
    return path


def test_a_two_camera_bag_imports_as_a_rig(tmp_path: Path) -> None:
    bag = _write_bag(tmp_path / "bag")
    seen: list[tuple[int, int]] = []
    cams = [
        parse_camera_spec("front=/front/camera/aligned_depth_to_color/image_raw"),
        parse_camera_spec("left=/left/camera/aligned_depth_to_color/image_raw"),
    ]
    summary = import_rig(bag, tmp_path / "rig", cams, on_frame=lambda d, t: seen.append((d, t)))
    assert seen[-1] == (6, 6)
    assert summary.cameras["left"].topics.color == "/left/camera/color/image_raw"
    assert summary.cameras["left"].topics.camera_info == "/left/camera/aligned_depth_to_color/camera_info"
    rig = read_rig(tmp_path / "rig")
    assert rig.cameras == ["front", "left"]
    frames = list(rig)
    assert [f.camera_id for f in frames] == ["front", "left"] * 3
    for f in frames:
        _, wd, ht, fx, y = next(c for c in CAMS if c[0] == f.camera_id)
        assert (f.intrinsics.width, f.intrinsics.height, f.intrinsics.fx) == (wd, ht, fx)
        assert f.frame.T_world_camera is not None
        assert f.frame.T_world_camera[1, 3] == pytest.approx(y)
    assert np.allclose(frames[3].frame.depth_m, 2.001)  # left, frame 1


def test_rig_import_refuses_bad_cameras_and_leaves_nothing(tmp_path: Path) -> None:
    bag = _write_bag(tmp_path / "bag", frames=1)
    out = tmp_path / "rig"
    d = "/front/camera/aligned_depth_to_color/image_raw"
    with pytest.raises(RecordingError, match="camera id 'front' appears twice"):
        import_rig(bag, out, [CameraTopics("front", d), CameraTopics("front", d.replace("front", "left"))])
    with pytest.raises(RecordingError, match="both name depth topic"):
        import_rig(bag, out, [CameraTopics("front", d), CameraTopics("left", d)])
    with pytest.raises(RecordingError, match="camera 'rear': depth topic '/rear/depth' is not in the bag"):
        import_rig(bag, out, [CameraTopics("front", d), CameraTopics("rear", "/rear/depth")])
    with pytest.raises(RecordingError, match="must read ID=DEPTH_TOPIC"):
        parse_camera_spec("front")
    assert not out.exists()
