"""Small synthetic D435-like bags written by the ``rosbags`` package (not by glareguard's code).

Scene: floor z = 0 and a wall x = WALL_X_M; the robot (``base_link``) drives along +x at
SPEED_M_S; the depth camera's optical frame sits CAM_OFFSET above/ahead of it looking along +x.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

TS = get_typestore(Stores.ROS2_JAZZY)
W, H = 32, 24
FX = FY = 20.0
CX, CY = 15.5, 11.5
WALL_X_M = 2.0
SPEED_M_S = 0.5
CAM_OFFSET = (0.1, 0.0, 0.5)
# Optical frame axes in base_link: x_cam = -y, y_cam = -z, z_cam = +x.
R_BASE_CAM = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
Q_BASE_CAM = (-0.5, 0.5, -0.5, 0.5)  # (x, y, z, w) of R_BASE_CAM
CAMERA_FRAME = "camera_depth_optical_frame"


def _header(stamp_ns: int, frame: str) -> Any:
    t = TS.types["builtin_interfaces/msg/Time"](sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)
    return TS.types["std_msgs/msg/Header"](stamp=t, frame_id=frame)


def camera_pose(stamp_ns: int) -> npt.NDArray[np.float64]:
    """T_odom_camera at ``stamp_ns`` (the expectation the importer must reproduce)."""
    pose = np.eye(4)
    pose[:3, :3] = R_BASE_CAM
    pose[:3, 3] = [SPEED_M_S * stamp_ns / 1e9 + CAM_OFFSET[0], CAM_OFFSET[1], CAM_OFFSET[2]]
    return pose


def depth_m(stamp_ns: int) -> npt.NDArray[np.float32]:
    """Ray-cast z-depth of floor and wall seen from ``camera_pose(stamp_ns)``."""
    pose = camera_pose(stamp_ns)
    u, v = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
    rays = np.stack([(u - CX) / FX, (v - CY) / FY, np.ones_like(u)], axis=-1) @ pose[:3, :3].T
    t_wall = (WALL_X_M - pose[0, 3]) / rays[..., 0]
    with np.errstate(divide="ignore"):
        t_floor = np.where(rays[..., 2] < 0, -pose[2, 3] / rays[..., 2], np.inf)
    out: npt.NDArray[np.float32] = np.minimum(t_wall, t_floor).astype(np.float32)
    return out


def rgb(stamp_ns: int) -> npt.NDArray[np.uint8]:
    img = np.zeros((H, W, 3), np.uint8)
    img[..., 0] = np.arange(W, dtype=np.uint8)[None, :] * 8
    img[..., 1] = np.arange(H, dtype=np.uint8)[:, None] * 10
    img[..., 2] = (stamp_ns // 10**8) % 256
    return img


def _image(stamp_ns: int, frame: str, data: npt.NDArray[Any], encoding: str) -> Any:
    raw = np.ascontiguousarray(data)
    return TS.types["sensor_msgs/msg/Image"](
        header=_header(stamp_ns, frame),
        height=raw.shape[0],
        width=raw.shape[1],
        encoding=encoding,
        is_bigendian=0,
        step=raw.shape[1] * (raw.itemsize * (raw.shape[2] if raw.ndim == 3 else 1)),
        data=raw.view(np.uint8).reshape(-1),
    )


def _camera_info(stamp_ns: int) -> Any:
    roi = TS.types["sensor_msgs/msg/RegionOfInterest"](
        x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
    )
    return TS.types["sensor_msgs/msg/CameraInfo"](
        header=_header(stamp_ns, CAMERA_FRAME),
        height=H,
        width=W,
        distortion_model="plumb_bob",
        d=np.zeros(5),
        k=np.array([FX, 0, CX, 0, FY, CY, 0, 0, 1], dtype=np.float64),
        r=np.eye(3).reshape(-1),
        p=np.array([FX, 0, CX, 0, 0, FY, CY, 0, 0, 0, 1, 0], dtype=np.float64),
        binning_x=0,
        binning_y=0,
        roi=roi,
    )


def _tf(stamp_ns: int, parent: str, child: str, xyz: tuple[float, ...], q: tuple[float, ...]) -> Any:
    t = TS.types
    tr = t["geometry_msgs/msg/Transform"](
        translation=t["geometry_msgs/msg/Vector3"](x=xyz[0], y=xyz[1], z=xyz[2]),
        rotation=t["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]),
    )
    ts = t["geometry_msgs/msg/TransformStamped"](
        header=_header(stamp_ns, parent), child_frame_id=child, transform=tr
    )
    return t["tf2_msgs/msg/TFMessage"](transforms=[ts])


def write_bag(
    path: Path,
    *,
    storage: str = "sqlite3",
    frames: int = 6,
    period_ns: int = 100_000_000,
    depth_encoding: str = "16UC1",
    color_encoding: str = "bgr8",
    color_offset_ns: int = 0,
    with_tf: bool = True,
    with_static_tf: bool = True,
    nan_holes: bool = False,
) -> Path:
    """Write a bag; returns the rosbag2 directory."""
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    img_t, info_t, tf_t = "sensor_msgs/msg/Image", "sensor_msgs/msg/CameraInfo", "tf2_msgs/msg/TFMessage"
    with Writer(path, version=9, storage_plugin=plugin) as w:
        c_depth = w.add_connection("/camera/aligned_depth_to_color/image_raw", img_t, typestore=TS)
        c_info = w.add_connection("/camera/aligned_depth_to_color/camera_info", info_t, typestore=TS)
        c_color = w.add_connection("/camera/color/image_raw", img_t, typestore=TS)
        c_tf = w.add_connection("/tf", tf_t, typestore=TS)
        c_static = w.add_connection("/tf_static", tf_t, typestore=TS)
        t0 = 1_000_000_000
        if with_static_tf:
            w.write(
                c_static,
                t0,
                TS.serialize_cdr(_tf(0, "base_link", CAMERA_FRAME, CAM_OFFSET, Q_BASE_CAM), tf_t),
            )
        for i in range(frames):
            s = t0 + i * period_ns
            if with_tf:
                base = (SPEED_M_S * s / 1e9, 0.0, 0.0)
                w.write(c_tf, s, TS.serialize_cdr(_tf(s, "odom", "base_link", base, (0, 0, 0, 1)), tf_t))
            d = depth_m(s)
            if nan_holes:
                d[:2, :] = np.nan
            if depth_encoding in ("16UC1", "mono16"):
                data: npt.NDArray[Any] = np.round(np.nan_to_num(d, nan=0.0) * 1000).astype(np.uint16)
            elif depth_encoding == "32FC1":
                data = d
            else:
                data = np.zeros((H, W, 3), np.uint8)
            w.write(c_depth, s, TS.serialize_cdr(_image(s, CAMERA_FRAME, data, depth_encoding), img_t))
            w.write(c_info, s, TS.serialize_cdr(_camera_info(s), info_t))
            col = rgb(s)
            if color_encoding == "bgr8":
                col = col[..., ::-1]
            elif color_encoding not in ("rgb8",):
                col = col[..., :2]  # e.g. yuv422: 2 bytes per pixel
            cs = s + color_offset_ns
            w.write(
                c_color,
                cs,
                TS.serialize_cdr(_image(cs, "camera_color_optical_frame", col, color_encoding), img_t),
            )
    return path


def plain_mcap(bag_dir: Path, out: Path) -> Path:
    """The MCAP storage file of a rosbag2 MCAP bag, copied out without its metadata.yaml."""
    (src,) = bag_dir.glob("*.mcap")
    shutil.copy(src, out)
    return out
