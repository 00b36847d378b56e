"""Source service settings: where frames come from and how fast they are published."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from glareguard.bus.settings import BusSettings
from glareguard.camera import CAMERA_ID_PATTERN
from glareguard.schemas.codec import DEFAULT_MAX_BYTES
from glareguard.schemas.messages import ROBOT_ID_PATTERN


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid")


class RigCamera(_Section):
    """One camera of a simulated rig, mounted on the robot base (x forward, y left, yaw from x to y)."""

    id: str = Field(pattern=CAMERA_ID_PATTERN)
    x_m: float = 0.0
    y_m: float = 0.0
    yaw_deg: float = 0.0


# The standard rig, in the order `rig_cameras` takes them: a front camera at the base, two side cameras
# looking left and right, a rear camera.
STANDARD_RIG: tuple[RigCamera, ...] = (
    RigCamera(id="front"),
    RigCamera(id="left", y_m=0.15, yaw_deg=90.0),
    RigCamera(id="right", y_m=-0.15, yaw_deg=-90.0),
    RigCamera(id="rear", x_m=-0.15, yaw_deg=180.0),
)


class SimSourceSettings(_Section):
    scene: Literal["corridor", "glass", "window"] = "corridor"
    glare: Literal["L0", "L1", "L2"] = "L2"
    seed: int = Field(default=0, ge=0)
    prerender_frames: int = Field(
        default=60,
        ge=0,
        description=(
            "render this many frames of the trajectory at start-up and replay them forwards and backwards "
            "(the ray-cast simulator renders below 30 FPS on a 2-core host: glareguard bench sim); "
            "0 renders live"
        ),
    )
    speed_m_s: float = Field(default=0.5, gt=0)
    camera_height_m: float = Field(default=0.3, gt=0)
    camera_pitch_deg: float = -10.0
    rig_cameras: int = Field(
        default=1, ge=1, le=4, description="the first N cameras of the standard rig: front, left, right, rear"
    )
    cameras: list[RigCamera] = Field(
        default_factory=list, description="a rig of your own (replaces rig_cameras); each at rate_hz"
    )

    def rig(self) -> tuple[RigCamera, ...]:
        """The cameras this simulator renders, each at ``rate_hz``."""
        return tuple(self.cameras) if self.cameras else STANDARD_RIG[: self.rig_cameras]


class RecordingSourceSettings(_Section):
    path: Path | None = Field(
        default=None,
        description="TUM-layout recording folder, or a rig folder (rig.yaml, one recording per camera)",
    )
    realtime: bool = Field(
        default=True, description="pace by the recording's timestamps; false: as fast as possible"
    )
    loop: bool = Field(default=False, description="start again at the end")
    camera_height_m: float = Field(
        default=0.3, gt=0, description="mount pose used when it has no groundtruth"
    )
    camera_pitch_deg: float = -10.0


class RealSenseSettings(_Section):
    width: int = 848
    height: int = 480
    fps: int = 30
    serial: str | None = None
    camera_height_m: float = Field(default=0.3, gt=0, description="fixed mount pose (no odometry input)")
    camera_pitch_deg: float = -10.0


class RosSourceSettings(_Section):
    """A live ROS 2 robot over rmw_zenoh (no ROS installation): the topics realsense2_camera and the
    robot's TF already publish. Topic names are fully qualified."""

    domain_id: int = Field(default=0, ge=0, le=232, description="ROS_DOMAIN_ID")
    connect: list[str] = Field(
        default_factory=lambda: ["tcp/127.0.0.1:7447"], description="the robot's rmw_zenohd router"
    )
    distro: Literal["jazzy", "humble"] = Field(
        default="jazzy", description="picks the type-hash part of keys"
    )
    node_name: str = "glareguard_source"
    depth_topic: str = "/camera/camera/aligned_depth_to_color/image_raw"
    color_topic: str | None = Field(
        default="/camera/camera/color/image_raw", description="null: depth only (no colour input)"
    )
    camera_info_topic: str = "/camera/camera/aligned_depth_to_color/camera_info"
    tf_topic: str = "/tf"
    tf_static_topic: str = "/tf_static"
    odometry_topic: str | None = Field(
        default=None, description="nav_msgs/Odometry as one more TF edge (frame_id -> child_frame_id)"
    )
    world_frame: str = Field(default="odom", description="frame of the poses, so of the costmap")
    sync_tolerance_s: float = Field(default=0.02, gt=0, description="depth/colour stamp difference")
    tf_tolerance_s: float = Field(
        default=0.05, ge=0, description="use the newest TF if it is at most this much older than the stamp"
    )
    tf_wait_s: float = Field(default=0.3, gt=0, description="how long a frame waits for colour and TF")
    restart_gap_s: float = Field(default=2.0, gt=0, description="a depth stream silent this long restarted")
    camera_info_timeout_s: float = Field(default=15.0, gt=0, description="start-up wait for CameraInfo")
    stamps: Literal["host", "message"] = Field(
        default="host",
        description="header stamp of each frame (so of the costmap, cloud and images the relay publishes): "
        "host: this host's clock when the frame went out; message: the depth image's own stamp, for a "
        "robot whose ROS clock is this host's wall clock (not sim time or an old bag), so Nav2 looks "
        "TF up at the capture time",
    )


class SourceSettings(_Section):
    robot_id: str = Field(default="robot", pattern=ROBOT_ID_PATTERN)
    bus: BusSettings = Field(default_factory=BusSettings)
    kind: Literal["sim", "recording", "realsense", "bag", "mcap", "ros"] = "sim"
    rate_hz: float = Field(
        default=30.0, gt=0, description="publishing rate for sim (recordings: see realtime)"
    )
    max_frames: int | None = Field(default=None, ge=1, description="stop after this many frames")
    flow: Literal["free", "lossless"] = Field(
        default="free",
        description="free: publish on schedule whatever the consumers do (a camera); lossless (replays): "
        "keep at most flow_window frames ahead of the newest costmap, so no stage overwrites a frame",
    )
    flow_window: int = Field(
        default=2,
        ge=1,
        description="lossless: frames in flight (the reliability stage holds one and works one)",
    )
    flow_timeout_s: float = Field(
        default=10.0,
        gt=0,
        description="lossless: go on without a costmap for a frame after this long (counted, logged)",
    )
    include_rgb: bool = True
    sim: SimSourceSettings = Field(default_factory=SimSourceSettings)
    recording: RecordingSourceSettings = Field(default_factory=RecordingSourceSettings)
    realsense: RealSenseSettings = Field(default_factory=RealSenseSettings)
    ros: RosSourceSettings = Field(default_factory=RosSourceSettings)
    heartbeat_period_s: float = Field(default=0.5, gt=0)
    max_message_bytes: int = Field(default=DEFAULT_MAX_BYTES, gt=0)
