"""Persistent-artifact stress test (Section III.C): does a glare artifact leak into the reference?

A clean sequence is rendered analytically (a box room with two pillars, seen by a D435-like camera
0.3 m above the floor, pitched -10 deg, driving at ``speed_mps`` with a slow yaw sway, depth noise drawn
from sigma(d)). Artifacts are injected the way glare behaves: a disc fixed in the image (it moves
with the viewpoint) whose depth is a phantom (0.4-0.8 x the true depth) or a spike (1.3-2 x), present
for ``length`` consecutive frames. For every artifact pixel in every frame where it is present, the
artifact *survives* when the reference depth D* there agrees with the artifact depth within the
consistency tolerance, i.e. the artifact would be labelled reliable. Survival rate = surviving
artifact pixel-frames / all artifact pixel-frames, for the temporal-filter reference (median over a
causal 5-frame window) and for the multi-view reference (a causal buffer of the current and 4 earlier
frames taken every ``stride`` frames, no future frames; with stride 1 it is the same 5-frame window). Paper: 45 % of 3-frame artifacts survive the temporal filter; multi-view: below 1.2 % even
for 5-frame artifacts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from glareguard.camera import Intrinsics
from glareguard.reference.multiview import MultiViewSettings, local_step, multiview_reference, tolerance
from glareguard.reference.sigma import SigmaModel
from glareguard.reference.temporal import TemporalSettings, temporal_reference

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]

STRESS_INTRINSICS = Intrinsics(width=320, height=240, fx=160.75, fy=160.0, cx=159.75, cy=119.75)

# Room [x0, x1] x [y0, y1] x [0, z1] and two axis-aligned pillars (min corner, max corner).
_ROOM = (np.array([-1.0, -2.0, 0.0]), np.array([12.0, 2.0, 2.6]))
_PILLARS = (
    (np.array([4.0, 0.6, 0.0]), np.array([4.5, 1.1, 2.6])),
    (np.array([7.0, -1.4, 0.0]), np.array([7.6, -0.8, 1.2])),
)


def camera_pose(
    x_m: float, y_m: float, yaw_rad: float, height_m: float = 0.3, pitch_deg: float = -10.0
) -> F64:
    """T_world_camera of a forward camera on a robot base at (x, y, yaw) (optical frame x right, y down)."""
    th = np.deg2rad(pitch_deg)
    fwd = np.array([np.cos(yaw_rad) * np.cos(th), np.sin(yaw_rad) * np.cos(th), np.sin(th)])
    right = np.array([np.sin(yaw_rad), -np.cos(yaw_rad), 0.0])
    down = np.cross(fwd, right)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = right, down, fwd, (x_m, y_m, height_m)
    return T


def render_depth(T_world_camera: F64, intrinsics: Intrinsics = STRESS_INTRINSICS) -> F32:
    """Exact depth (z in the camera frame) of the stress room for one pose."""
    h, w = intrinsics.shape
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    rays = np.stack(
        [(u - intrinsics.cx) / intrinsics.fx, (v - intrinsics.cy) / intrinsics.fy, np.ones_like(u)]
    )
    d = np.einsum("ij,jhw->ihw", T_world_camera[:3, :3], rays)  # world direction with camera z = 1
    o = T_world_camera[:3, 3].reshape(3, 1, 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        lo, hi = _ROOM
        # inside the room: the exit distance of the room box
        t1 = np.where(inv > 0, (hi.reshape(3, 1, 1) - o) * inv, (lo.reshape(3, 1, 1) - o) * inv)
        t = np.min(np.where(np.isfinite(t1), t1, np.inf), axis=0)
        for plo, phi in _PILLARS:
            ta = (plo.reshape(3, 1, 1) - o) * inv
            tb = (phi.reshape(3, 1, 1) - o) * inv
            tn = np.max(np.minimum(ta, tb), axis=0)
            tf = np.min(np.maximum(ta, tb), axis=0)
            hit = (tn <= tf) & (tn > 0)
            t = np.where(hit & (tn < t), tn, t)
    return np.where(np.isfinite(t), t, 0.0).astype(np.float32)


def clean_sequence(
    frames: int,
    seed: int,
    speed_mps: float = 0.5,
    fps: float = 30.0,
    sigma: SigmaModel | None = None,
    intrinsics: Intrinsics = STRESS_INTRINSICS,
) -> tuple[list[F32], list[F64]]:
    """Noisy-but-glare-free depth maps and poses of one drive through the stress room."""
    rng = np.random.default_rng(seed)
    sig = sigma or SigmaModel()
    x0 = rng.uniform(0.0, 1.5)
    y0 = rng.uniform(-0.5, 0.5)
    phase = rng.uniform(0, 2 * np.pi)
    depths, poses = [], []
    for i in range(frames):
        t = i / fps
        yaw = 0.15 * np.sin(0.8 * t + phase)
        T = camera_pose(x0 + speed_mps * t, y0 + 0.2 * np.sin(0.5 * t + phase), yaw)
        d = render_depth(T, intrinsics)
        noisy = d + rng.standard_normal(d.shape).astype(np.float32) * sig(d)
        depths.append(np.where((d > 0.17) & (d < 10.0), noisy, 0.0).astype(np.float32))
        poses.append(T)
    return depths, poses


@dataclass(frozen=True)
class SurvivalResult:
    """Survival rates (fraction of artifact pixel-frames that the reference labels as reliable)."""

    length: int
    artifacts: int
    pixel_frames: int
    temporal_survival: float
    multiview_survival: float


def _survives(reference: F32, artifact: F32, mask: npt.NDArray[np.bool_], s: MultiViewSettings) -> int:
    tol = tolerance(artifact, local_step(artifact), s)
    ok = mask & (reference > 0) & (np.abs(reference - artifact) <= tol)
    return int(ok.sum())


def run_stress(
    lengths: tuple[int, ...] = (1, 2, 3, 4, 5),
    artifacts_per_length: int = 20,
    seed: int = 0,
    speed_mps: float = 0.5,
    window: int = 5,
    stride: int = 4,
) -> list[SurvivalResult]:
    """Inject ``artifacts_per_length`` artifacts of each length and measure survival (module docstring)."""
    mv = MultiViewSettings(past_frames=window - 1, future_frames=0, stride=stride)
    tf = TemporalSettings(past_frames=window - 1, future_frames=0, min_valid=(window + 1) // 2)
    rng = np.random.default_rng(seed)
    h, w = STRESS_INTRINSICS.shape
    vv, uu = np.mgrid[0:h, 0:w]
    results = []
    for length in lengths:
        survived_t = survived_m = total = 0
        for a in range(artifacts_per_length):
            start = (window - 1) * stride  # the multi-view buffer is full when the artifact appears
            n = start + length + 1
            depths, poses = clean_sequence(n, seed=int(rng.integers(1 << 31)), speed_mps=speed_mps)
            radius = rng.uniform(6, 16)
            cu, cv = rng.uniform(40, w - 40), rng.uniform(90, h - 20)
            disc = (uu - cu) ** 2 + (vv - cv) ** 2 <= radius**2
            factor = rng.uniform(0.4, 0.8) if a % 2 == 0 else rng.uniform(1.3, 2.0)
            base = depths[start]
            art_depth = np.where(disc & (base > 0), base * np.float32(factor), 0.0).astype(np.float32)
            mask = art_depth > 0
            for k in range(start, start + length):
                depths[k] = np.where(mask, art_depth, depths[k]).astype(np.float32)
            for k in range(start, start + length):
                ref_t = temporal_reference(depths, k, tf)
                ref_m = multiview_reference(depths, poses, k, STRESS_INTRINSICS, mv)
                survived_t += _survives(ref_t, art_depth, mask, mv)
                survived_m += _survives(ref_m, art_depth, mask, mv)
                total += int(mask.sum())
        results.append(
            SurvivalResult(
                length=length,
                artifacts=artifacts_per_length,
                pixel_frames=total,
                temporal_survival=survived_t / max(total, 1),
                multiview_survival=survived_m / max(total, 1),
            )
        )
    return results
