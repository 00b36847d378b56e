"""Frame providers of the source service: the simulator, a TUM-layout recording or a rig of them
(``glareguard.recording.rig``, chosen when the folder holds ``rig.yaml``), a live RealSense.

Each provider has ``intrinsics`` and ``next()`` returning a ``SourceFrame`` (or None at the end) and,
for recordings, the recording time of the frame so the node can pace in real time.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from glareguard.camera import Intrinsics
from glareguard.errors import ServiceError
from glareguard.schemas.messages import DEFAULT_CAMERA_ID
from glareguard.services.source.settings import (
    RealSenseSettings,
    RecordingSourceSettings,
    SimSourceSettings,
    SourceSettings,
)

log = logging.getLogger("glareguard.source")


@dataclass(frozen=True)
class SourceFrame:
    depth_m: npt.NDArray[np.float32]
    T_world_camera: npt.NDArray[np.float64]
    rgb: npt.NDArray[np.uint8] | None = None
    media_time_s: float | None = None  # recording timestamp (pacing); None: pace at rate_hz
    stamp_ns: int | None = None  # the capture stamp to publish; None: the host clock at publishing
    camera_id: str = DEFAULT_CAMERA_ID  # the rig's camera that took it
    # the wire's uint16 depth at the provider's depth_scale, when the provider has it: published as is
    # (it must be depth_m quantised, schemas.messages.quantise_depth), so no frame is quantised twice
    depth_units: npt.NDArray[np.uint16] | None = None
    intrinsics: Intrinsics | None = None  # this frame's camera model; None: the provider's


class FrameProvider(Protocol):
    intrinsics: Intrinsics

    def next(self) -> SourceFrame | None: ...
    def close(self) -> None: ...


def mount_pose(height_m: float, pitch_deg: float) -> npt.NDArray[np.float64]:
    """Camera on a robot at the world origin looking along +x, ``pitch_deg`` < 0 tilting down."""
    from glareguard.sim import camera_pose

    return camera_pose(0.0, 0.0, 0.0, height_m, pitch_deg)


class SimProvider:
    """Simulated D435 frames along a collision-free trajectory (pre-rendered, replayed back and forth).

    A rig (``sim.rig_cameras`` or ``sim.cameras``) renders every camera at every trajectory pose, each
    from its own mount on the base; ``next()`` hands out one instant's frames, camera after camera, and
    ``cameras_per_instant`` tells the node how many frames share one period.
    """

    def __init__(self, cfg: SimSourceSettings, rate_hz: float) -> None:
        from glareguard.camera import D435_848x480
        from glareguard.sim import make_scene
        from glareguard.sim.rig import rig_simulators
        from glareguard.sim.trajectory import make_trajectory

        scene = make_scene(cfg.scene, cfg.seed)
        self.rig = cfg.rig()
        # one simulator per camera (each camera's artifact sequence is its own)
        self.sims = rig_simulators(
            scene,
            cfg.glare,
            len(self.rig),
            D435_848x480,
            seed=cfg.seed,
            camera_height_m=cfg.camera_height_m,
            camera_pitch_deg=cfg.camera_pitch_deg,
        )
        self.sim = self.sims[0]
        self.intrinsics = D435_848x480
        self.cameras_per_instant = len(self.rig)
        n = cfg.prerender_frames if cfg.prerender_frames > 0 else 100_000
        self.trajectory = make_trajectory(scene, n, seed=cfg.seed, fps=rate_hz, speed_m_s=cfg.speed_m_s)
        self._i = 0
        self._cache: list[SourceFrame] = []
        if cfg.prerender_frames > 0:
            log.info(
                "pre-rendering %d frames x %d cameras of %s at %s", n, len(self.rig), cfg.scene, cfg.glare
            )
            # quantised once here, not at every replay of the loop
            self._cache = [self._render(i, quantise=True) for i in range(n * len(self.rig))]
            log.info("pre-rendering done")

    def _render(self, i: int, quantise: bool = False) -> SourceFrame:
        """Frame ``i``: trajectory pose ``i // cameras``, camera ``i % cameras`` of the rig."""
        from glareguard.schemas.messages import quantise_depth
        from glareguard.sim.rig import mount_base_pose

        pose_i, cam_i = divmod(i, len(self.rig))
        cam = self.rig[cam_i]
        x, y, yaw = (float(v) for v in self.trajectory.poses[pose_i])
        sim = self.sims[cam_i]
        f = sim.render(sim.camera_pose(*mount_base_pose(cam, x, y, yaw)))
        units = quantise_depth(f.depth_m, self.intrinsics.depth_scale) if quantise else None
        return SourceFrame(
            depth_m=f.depth_m, T_world_camera=f.T_world_camera, rgb=f.rgb, camera_id=cam.id, depth_units=units
        )

    def next(self) -> SourceFrame | None:
        instant, cam_i = divmod(self._i, len(self.rig))
        self._i += 1
        if not self._cache:
            return self._render((instant % len(self.trajectory)) * len(self.rig) + cam_i)
        n = len(self._cache) // len(self.rig)
        period = max(2 * n - 2, 1)  # ping-pong keeps the motion continuous
        k = instant % period
        return self._cache[(k if k < n else period - k) * len(self.rig) + cam_i]

    def close(self) -> None:
        self._cache.clear()


class RecordingProvider:
    """Frames of a TUM-layout recording (``glareguard.recording``); a fixed mount pose when it has none."""

    def __init__(self, cfg: RecordingSourceSettings) -> None:
        from glareguard.recording import read_recording

        if cfg.path is None:
            raise ServiceError("source kind 'recording' needs recording.path (a TUM-layout folder)")
        self.rec = read_recording(cfg.path)
        self.intrinsics = self.rec.intrinsics
        self.loop = cfg.loop
        self._mount = mount_pose(cfg.camera_height_m, cfg.camera_pitch_deg)
        if not getattr(self.rec, "has_poses", False):
            log.warning("recording %s has no groundtruth poses: using the fixed mount pose", cfg.path)
        self._i = 0
        self._offset_s = 0.0
        self._span_s = 0.0

    def next(self) -> SourceFrame | None:
        n = len(self.rec)
        if self._i >= n:
            if not self.loop:
                return None
            ts = self.rec.timestamps
            step = float(np.median(np.diff(ts))) if n > 1 else 1.0
            self._offset_s += float(ts[-1] - ts[0]) + step
            self._i = 0
        f = self.rec.frame(self._i)
        self._i += 1
        pose = f.T_world_camera if f.T_world_camera is not None else self._mount
        return SourceFrame(
            depth_m=f.depth_m, T_world_camera=pose, rgb=f.rgb, media_time_s=f.timestamp + self._offset_s
        )

    def close(self) -> None:
        pass


class RigRecordingProvider:
    """Frames of a rig recording (``glareguard.recording.rig``: ``rig.yaml`` and one TUM-layout
    recording per camera), all cameras merged in timestamp order; each frame carries its camera's id
    and camera model, and its recording time paces it (a rig's cameras at one instant go out together).
    """

    def __init__(self, cfg: RecordingSourceSettings) -> None:
        from glareguard.recording import read_rig

        if cfg.path is None:
            raise ServiceError("source kind 'recording' needs recording.path (a TUM-layout or rig folder)")
        self.rig = read_rig(cfg.path)
        self.intrinsics = self.rig.intrinsics(self.rig.cameras[0])
        self.loop = cfg.loop
        self._mount = mount_pose(cfg.camera_height_m, cfg.camera_pitch_deg)
        for cid, rec in self.rig.recordings.items():
            if not rec.has_poses:
                log.warning(
                    "rig %s camera %s has no groundtruth poses: using the fixed mount pose", cfg.path, cid
                )
        self._i = 0
        self._offset_s = 0.0

    def next(self) -> SourceFrame | None:
        n = len(self.rig)
        if self._i >= n:
            if not self.loop:
                return None
            ts = np.unique(self.rig.timestamps)
            step = float(np.median(np.diff(ts))) if len(ts) > 1 else 1.0
            self._offset_s += float(ts[-1] - ts[0]) + step
            self._i = 0
        rf = self.rig.frame(self._i)
        self._i += 1
        f = rf.frame
        pose = f.T_world_camera if f.T_world_camera is not None else self._mount
        return SourceFrame(
            depth_m=f.depth_m,
            T_world_camera=pose,
            rgb=f.rgb,
            media_time_s=f.timestamp + self._offset_s,
            camera_id=rf.camera_id,
            intrinsics=rf.intrinsics,
        )

    def close(self) -> None:
        pass


class RealSenseProvider:
    """A live D435 through pyrealsense2 (the ``realsense`` extra), depth aligned to colour."""

    def __init__(self, cfg: RealSenseSettings) -> None:
        try:
            import pyrealsense2 as rs
        except ImportError as exc:
            raise ServiceError(
                "source kind 'realsense' needs pyrealsense2 (the 'realsense' extra of glareguard): pip install pyrealsense2"
            ) from exc
        self._rs: Any = rs
        ctx = rs.context()
        if len(ctx.query_devices()) == 0:
            raise ServiceError("no RealSense camera found (is it plugged in and visible to this user?)")
        config = rs.config()
        if cfg.serial:
            config.enable_device(cfg.serial)
        config.enable_stream(rs.stream.depth, cfg.width, cfg.height, rs.format.z16, cfg.fps)
        config.enable_stream(rs.stream.color, cfg.width, cfg.height, rs.format.rgb8, cfg.fps)
        self._pipe = rs.pipeline()
        try:
            profile = self._pipe.start(config)
        except RuntimeError as exc:
            raise ServiceError(f"cannot start the RealSense pipeline: {exc}") from exc
        self._align = rs.align(rs.stream.color)
        scale = 1.0 / profile.get_device().first_depth_sensor().get_depth_scale()
        vp = profile.get_stream(rs.stream.color).as_video_stream_profile().get_intrinsics()
        self.intrinsics = Intrinsics(
            width=vp.width, height=vp.height, fx=vp.fx, fy=vp.fy, cx=vp.ppx, cy=vp.ppy, depth_scale=scale
        )
        self._pose = mount_pose(cfg.camera_height_m, cfg.camera_pitch_deg)

    def next(self) -> SourceFrame | None:
        frames = self._align.process(self._pipe.wait_for_frames(5000))
        units = np.array(frames.get_depth_frame().get_data(), dtype=np.uint16)  # z16 at depth_scale
        depth = units.astype(np.float32) / np.float32(self.intrinsics.depth_scale)
        rgb = np.asanyarray(frames.get_color_frame().get_data()).astype(np.uint8)
        return SourceFrame(depth_m=depth, T_world_camera=self._pose, rgb=rgb, depth_units=units)

    def close(self) -> None:
        self._pipe.stop()


def make_provider(settings: SourceSettings) -> FrameProvider:
    if settings.kind == "sim":
        return SimProvider(settings.sim, settings.rate_hz)
    if settings.kind == "recording":
        from glareguard.recording import is_rig

        path = settings.recording.path
        if path is not None and is_rig(path):  # a folder with rig.yaml: one recording per camera
            return RigRecordingProvider(settings.recording)
        return RecordingProvider(settings.recording)
    if settings.kind in ("bag", "mcap"):
        from glareguard.services.source.replay import BagProvider, McapReplayProvider

        path = settings.recording.path
        if path is None:
            raise ServiceError(f"source kind {settings.kind!r} needs recording.path (a bag or .mcap file)")
        if settings.kind == "bag":
            return BagProvider(path, loop=settings.recording.loop)
        return McapReplayProvider(path, robot_id=settings.robot_id)
    if settings.kind == "ros":
        from glareguard.extras import require

        require("ros", "rosbags", what="source kind 'ros'")
        from glareguard.services.source.ros_input import RosProvider

        return RosProvider(settings.ros)
    return RealSenseProvider(settings.realsense)
