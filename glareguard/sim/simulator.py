"""The glare simulator: a D435-like camera on a robot in a ``Scene``, at a glare level.

``render`` ray-casts the scene, shades RGB (with the glare cues), and corrupts the depth with the
failure modes of ``glareguard.sim.corruption``. It is stateful per sequence: artifact blobs and the
drifting modulation fields persist over frames and advance one step per rendered frame; ``reset``
starts the sequence again, and the same seed gives identical frames.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from glareguard.camera import D435_848x480, Intrinsics, check_pose
from glareguard.errors import InputError
from glareguard.sim import materials as M
from glareguard.sim.blobs import BlobField, value_noise
from glareguard.sim.corruption.apply import corrupt
from glareguard.sim.corruption.noise import BASELINE_M
from glareguard.sim.corruption.profile import GLARE_LEVELS, GlareProfile, glare_profile
from glareguard.sim.raycast import RayHits, cast
from glareguard.sim.scene import Scene
from glareguard.sim.scenes import SCENES
from glareguard.sim.shading import shade
from glareguard.sim.tabletop import TABLETOP

RANGE_MIN_M = 0.17
RANGE_MAX_M = 10.0
_MAX_LIGHTS = 6
AE_TARGET = 0.3  # mean linear luminance the RGB auto-exposure aims for
_CATEGORIES = (*SCENES, TABLETOP)  # the navigation scenes, then the table-top training scenes


@dataclass(frozen=True)
class SimFrame:
    """One rendered frame.

    ``rgb`` uint8 (H, W, 3); ``depth_m`` float32 (H, W) corrupted D435 depth, 0 = no measurement;
    ``depth_gt_m`` float32 (H, W) true depth of the first surface (glass included), 0 outside
    0.17-10 m; ``T_world_camera`` float64 (4, 4); ``artifact_code`` uint8 (H, W), index into
    ``glareguard.sim.corruption.ARTIFACT_NAMES`` (which failure mode decided the pixel); ``index`` the
    frame number within the sequence.
    """

    rgb: npt.NDArray[np.uint8]
    depth_m: npt.NDArray[np.float32]
    depth_gt_m: npt.NDArray[np.float32]
    T_world_camera: npt.NDArray[np.float64]
    artifact_code: npt.NDArray[np.uint8]
    index: int


def camera_pose(
    x_m: float, y_m: float, yaw_rad: float, height_m: float, pitch_deg: float
) -> npt.NDArray[np.float64]:
    """``T_world_camera`` of an optical frame (x right, y down, z forward) on a robot base at (x, y, yaw)."""
    p = np.deg2rad(pitch_deg)
    xc = np.array([np.sin(yaw_rad), -np.cos(yaw_rad), 0.0])
    zc = np.array([np.cos(p) * np.cos(yaw_rad), np.cos(p) * np.sin(yaw_rad), np.sin(p)])
    yc = np.cross(zc, xc)
    t = np.eye(4)
    t[:3, 0], t[:3, 1], t[:3, 2] = xc, yc, zc
    t[:3, 3] = (x_m, y_m, height_m)
    return t


class Simulator:
    """Render frames of ``scene`` at glare ``glare`` (L0, L1, L2) from a D435-like camera."""

    def __init__(
        self,
        scene: Scene,
        glare: str,
        intrinsics: Intrinsics = D435_848x480,
        seed: int = 0,
        camera_height_m: float = 0.3,
        camera_pitch_deg: float = -10.0,
        profile: GlareProfile | None = None,
    ) -> None:
        if glare not in GLARE_LEVELS:
            raise InputError(f"unknown glare level {glare!r}; choose one of {', '.join(GLARE_LEVELS)}")
        if scene.category not in _CATEGORIES:
            raise InputError(f"unknown scene category {scene.category!r}")
        if seed < 0:
            raise InputError(f"seed must be >= 0, got {seed}")
        if not 0.05 <= camera_height_m < scene.ceiling_z_m:
            raise InputError(f"camera_height_m must lie in [0.05, ceiling), got {camera_height_m}")
        if not -60.0 <= camera_pitch_deg <= 30.0:
            raise InputError(f"camera_pitch_deg must lie in [-60, 30], got {camera_pitch_deg}")
        self.scene = scene
        self.glare = glare
        self.intrinsics = intrinsics
        self.seed = seed
        self.camera_height_m = camera_height_m
        self.camera_pitch_deg = camera_pitch_deg
        self.profile = profile if profile is not None else glare_profile(scene.category, glare)
        if self.profile.artifact_clock not in ("frames", "view"):
            raise InputError(
                f"artifact_clock must be 'frames' or 'view', got {self.profile.artifact_clock!r}"
            )
        self._params = self.profile.as_array()
        self._boxes = np.ascontiguousarray(np.concatenate([scene.boxes, scene.windows], axis=0))
        self._box_mat = np.concatenate(
            [scene.box_material, np.full(len(scene.windows), M.WINDOW, np.int32)]
        ).astype(np.int32)
        xmin, ymin, xmax, ymax = scene.bounds_xy_m
        self._room = np.array([xmin, ymin, 0.0, xmax, ymax, scene.ceiling_z_m])
        self._glossy = np.ascontiguousarray(M.MATERIALS[:, M.GLOSSY])
        self._glass_cyls = np.ascontiguousarray(scene.glass_cylinders, dtype=np.float64).reshape(-1, 5)
        self._hits = RayHits.empty(intrinsics.height, intrinsics.width)
        self.reset()

    def camera_pose(self, x_m: float, y_m: float, yaw_rad: float) -> npt.NDArray[np.float64]:
        """``T_world_camera`` for a robot base pose, with this simulator's mount height and pitch."""
        return camera_pose(x_m, y_m, yaw_rad, self.camera_height_m, self.camera_pitch_deg)

    def reset(self) -> None:
        """Start the sequence again: fresh artifact state from the seed; frame index 0."""
        h, w = self.intrinsics.height, self.intrinsics.width
        rng = np.random.default_rng(
            [
                self.seed,
                self.scene.seed,
                GLARE_LEVELS.index(self.glare),
                _CATEGORIES.index(self.scene.category),
            ]
        )
        self._rng = rng
        scale = h / 480.0
        self._spikes = BlobField(self.profile.spike_blobs, w, h, rng)
        self._holes = BlobField(self.profile.hole_blobs, w, h, rng)
        self._edge_tex = value_noise(w, h, 6.0 * scale, rng)
        self._lf = value_noise(2 * w, 2 * h, 40.0 * scale, rng, uniform=True)
        self._lf2 = value_noise(2 * w, 2 * h, 25.0 * scale, rng, uniform=True)
        self._gauss = rng.standard_normal((h, w)).astype(np.float32)
        self._lf_pos = rng.uniform(0, [h, w, h, w])
        self._lf_vel = rng.normal(0, 0.7 * scale, 4)
        self._frame = 0
        self._pending = False  # the "view" clock: advance once the next pose is known
        self._last_pose: npt.NDArray[np.float64] | None = None
        self._exposure: float | None = None
        self._hole_map = np.empty((h, w), np.int32)
        self._spike_map = np.empty((h, w), np.int32)

    @property
    def frame_index(self) -> int:
        return self._frame + int(self._pending)

    def _clock_step(self, T: npt.NDArray[np.float64]) -> float:
        """The "view" clock's step for a frame at ``T``: travel and turn since the last frame, in units of
        the profile's view_step_m / view_step_deg, at most 1."""
        last = self._last_pose
        if last is None:
            return 1.0
        pr = self.profile
        move = float(np.linalg.norm(T[:3, 3] - last[:3, 3])) / pr.view_step_m
        cos = float(np.clip((np.trace(last[:3, :3].T @ T[:3, :3]) - 1.0) / 2.0, -1.0, 1.0))
        turn = math.degrees(math.acos(cos)) / pr.view_step_deg
        return min(1.0, move + turn)

    def render(self, T_world_camera: npt.NDArray[np.float64]) -> SimFrame:
        """Render the next frame of the sequence from ``T_world_camera`` (4x4, rigid)."""
        check_pose(T_world_camera, "T_world_camera")
        T = np.asarray(T_world_camera, dtype=np.float64)
        if self._pending:
            self._pending = False
            self._advance(self._clock_step(T))
        self._last_pose = T.copy()
        k, sc, pr, hits = self.intrinsics, self.scene, self.profile, self._hits
        o = np.ascontiguousarray(T[:3, 3])
        rot = np.ascontiguousarray(T[:3, :3])
        cast(
            o,
            rot,
            k.fx,
            k.fy,
            k.cx,
            k.cy,
            k.width,
            k.height,
            self._boxes,
            self._box_mat,
            sc.cylinders,
            sc.cylinder_material,
            sc.glass,
            self._glass_cyls,
            sc.floor_material,
            sc.ceiling_z_m,
            self._room,
            self._glossy,
            20.0,
            hits.depth_gt,
            hits.depth_opaque,
            hits.depth_mirror,
            hits.pane_field,
            hits.material,
            hits.opaque_material,
            hits.point,
            hits.normal,
            hits.glass_normal,
            hits.ray,
            int(sc.seed),
        )
        lights = sc.lights
        if len(lights) > _MAX_LIGHTS:
            # The nearest LEDs carry nearly all the diffuse light; far ones are reduced to the ambient.
            order = np.argsort(np.sum((lights[:, :2] - o[:2]) ** 2, axis=1))
            lights = np.ascontiguousarray(lights[np.sort(order[:_MAX_LIGHTS])])
        h, w = k.height, k.width
        rgb = np.empty((h, w, 3), np.uint8)
        spec = np.empty((h, w), np.float32)
        sun = np.empty((h, w), np.float32)
        lum = np.zeros(1, np.float64)
        args = (
            o, np.ascontiguousarray(T[:3, 2]), hits.depth_gt, hits.depth_opaque, hits.material,
            hits.opaque_material, hits.point, hits.normal, hits.glass_normal, hits.ray, M.MATERIALS, lights,
            sc.windows, sc.sun_dir, pr.led, pr.window, pr.sun, pr.gloss, pr.ambient, pr.glass_wall,
        )  # fmt: skip
        if self._exposure is None:
            # First frame of a sequence: meter the scene once, as the camera's auto-exposure would.
            shade(*args, 1.0, self.seed, self._frame, rgb, spec, sun, lum)
            self._exposure = AE_TARGET / max(float(lum[0]), 1e-3)
        shade(*args, self._exposure, self.seed, self._frame, rgb, spec, sun, lum)
        # Auto-exposure settles over a few frames; highlights and sun patches still clip.
        self._exposure = 0.6 * self._exposure + 0.4 * AE_TARGET / max(float(lum[0]), 1e-3)
        self._spikes.render(self._edge_tex, self._spike_map)
        self._holes.render(self._edge_tex, self._hole_map)
        pos = self._lf_pos.astype(np.int64)
        depth = np.empty((h, w), np.float32)
        code = np.empty((h, w), np.uint8)
        g = self._rng_frame_offsets()
        corrupt(
            hits.depth_gt,
            hits.depth_opaque,
            hits.depth_mirror,
            hits.pane_field,
            hits.material,
            hits.opaque_material,
            hits.normal,
            hits.ray,
            spec,
            sun,
            self._hole_map,
            self._spike_map,
            self._spikes.values,
            self._lf,
            int(pos[0]),
            int(pos[1]),
            self._lf2,
            int(pos[2]),
            int(pos[3]),
            self._gauss,
            g[0],
            g[1],
            M.MATERIALS,
            self._params,
            k.fx * BASELINE_M,
            self.seed,
            self._frame,
            RANGE_MIN_M,
            RANGE_MAX_M,
            depth,
            code,
        )
        gt = hits.depth_gt.copy()
        gt[(gt < RANGE_MIN_M) | (gt > RANGE_MAX_M)] = 0.0
        frame = SimFrame(
            rgb=rgb,
            depth_m=depth,
            depth_gt_m=gt,
            T_world_camera=T.copy(),
            artifact_code=code,
            index=self._frame,
        )
        if self.profile.artifact_clock == "view":
            self._pending = True
        else:
            self._advance(1.0)
        return frame

    def _rng_frame_offsets(self) -> tuple[int, int]:
        h, w = self.intrinsics.height, self.intrinsics.width
        return int(self._rng.integers(0, h)), int(self._rng.integers(0, w))

    def _advance(self, dt: float) -> None:
        self._frame += 1
        self._spikes.step(dt)
        self._holes.step(dt)
        h, w = self.intrinsics.height, self.intrinsics.width
        lim = np.array([h, w, h, w], np.float64)
        self._lf_vel = 0.9 * self._lf_vel + self._rng.normal(0, 0.3, 4) * (h / 480.0)
        p = self._lf_pos + self._lf_vel * dt
        # Reflect at the borders of the doubled texture so the window stays inside it.
        over = p > lim - 1
        under = p < 0
        p[over] = 2 * (lim[over] - 1) - p[over]
        p[under] = -p[under]
        self._lf_vel[over | under] *= -1
        self._lf_pos = np.clip(p, 0, lim - 1)
