"""Pinhole camera intrinsics and rigid-pose checks shared by the simulator, fusion and training.

Frames follow docs/design.md section 2: the camera optical frame is x right, y down, z forward; a pose is the 4x4
``T_world_camera`` that maps camera-frame points into the world frame (z up, floor at z = 0).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from pydantic import BaseModel, ConfigDict, Field

from glareguard.errors import InputError


class Intrinsics(BaseModel):
    """Pinhole intrinsics plus the depth PNG scale (units per metre: RealSense 1000, TUM 5000)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    width: int = Field(gt=0)
    height: int = Field(gt=0)
    fx: float = Field(gt=0)
    fy: float = Field(gt=0)
    cx: float
    cy: float
    depth_scale: float = Field(default=1000.0, gt=0)

    @property
    def shape(self) -> tuple[int, int]:
        """Image shape as numpy sees it: (rows, cols)."""
        return (self.height, self.width)

    def matrix(self) -> npt.NDArray[np.float64]:
        """The 3x3 camera matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def scaled(self, width: int, height: int) -> Intrinsics:
        """Intrinsics of the same camera resampled to ``width`` x ``height`` (pixel-centre convention)."""
        sx, sy = width / self.width, height / self.height
        return Intrinsics(
            width=width,
            height=height,
            fx=self.fx * sx,
            fy=self.fy * sy,
            cx=(self.cx + 0.5) * sx - 0.5,
            cy=(self.cy + 0.5) * sy - 0.5,
            depth_scale=self.depth_scale,
        )


# A camera of a multi-camera rig (docs/design.md section 5): the wire's camera_id and a rig recording's
# folder names follow it.
CAMERA_ID_PATTERN = r"^[a-z][a-z0-9_\-]{0,31}$"

# D435 depth stream at 848x480 (87 deg x 58 deg field of view), as the paper's Table II runs it.
D435_848x480 = Intrinsics(width=848, height=480, fx=426.0, fy=426.0, cx=424.0, cy=240.0, depth_scale=1000.0)


def check_pose(pose: npt.NDArray[np.floating], name: str = "T_world_camera", tol: float = 1e-4) -> None:
    """Raise ``InputError`` unless ``pose`` is a finite 4x4 rigid transform (orthonormal, det +1).

    The tests are ``np.allclose``'s (``|a - b| <= tol + 1e-5 |b|``) on R R^T against I and on the last
    row, and ``|det R - 1| <= tol``, in plain Python on the 16 numbers: every message and every fused
    frame is checked, and numpy's per-call overhead was most of the cost.
    """
    arr = np.asarray(pose)
    if arr.shape != (4, 4):
        raise InputError(f"{name} must have shape (4, 4), got {arr.shape}")
    m = arr.astype(np.float64).tolist()
    if not all(math.isfinite(v) for row in m for v in row):
        raise InputError(f"{name} contains NaN or inf")

    def close(a: float, b: float) -> bool:
        return abs(a - b) <= tol + 1e-5 * abs(b)

    r = [row[:3] for row in m[:3]]
    orthonormal = all(
        close(sum(r[i][k] * r[j][k] for k in range(3)), 1.0 if i == j else 0.0)
        for i in range(3)
        for j in range(3)
    )
    det = (
        r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
        - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
        + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0])
    )
    if not orthonormal or abs(det - 1.0) > tol:
        raise InputError(f"{name} is not rigid: its rotation block is not orthonormal with determinant +1")
    if not all(close(v, w) for v, w in zip(m[3], (0.0, 0.0, 0.0, 1.0), strict=True)):
        raise InputError(f"{name} last row must be [0, 0, 0, 1], got {arr[3].tolist()}")


def backproject(
    depth_m: npt.NDArray[np.float32] | npt.NDArray[np.float64],
    intrinsics: Intrinsics,
    valid: npt.NDArray[np.bool_] | None = None,
    stride: int = 1,
) -> npt.NDArray[np.float64]:
    """Camera-frame points, float64 (3, N), of the measured pixels on a ``stride`` x ``stride`` lattice.

    ``depth_m`` is (H, W) metres, float32 or float64, with (H, W) = ``intrinsics.shape`` and 0 = no
    measurement. Pixel (u, v) = (column, row) on the lattice ``u, v = 0, stride, 2 stride, ...`` with
    depth d becomes x = (u - cx) / fx * d, y = (v - cy) / fy * d, z = d: integer pixel indices (the
    intrinsics' cx, cy are in the same index coordinates, no + 0.5), d widened to float64 first (exact),
    evaluated in exactly that order. A pixel is used where d > 0 and, if given, ``valid`` (a (H, W) bool
    mask: a range gate, a label) is True; points come in row-major pixel order. Raises ``InputError``
    on any other shape or dtype, or ``stride < 1``.
    """
    if not isinstance(depth_m, np.ndarray):
        raise InputError(f"depth_m must be a float32 or float64 numpy array, got {type(depth_m).__name__}")
    if depth_m.dtype not in (np.float32, np.float64):
        raise InputError(f"depth_m must be a float32 or float64 array, got {depth_m.dtype}")
    if depth_m.shape != intrinsics.shape:
        raise InputError(f"depth_m must have shape {intrinsics.shape}, got {depth_m.shape}")
    if valid is not None and (
        not isinstance(valid, np.ndarray) or valid.dtype != np.bool_ or valid.shape != depth_m.shape
    ):
        raise InputError(f"valid must be None or a bool array of shape {depth_m.shape}")
    if isinstance(stride, bool) or not isinstance(stride, int) or stride < 1:
        raise InputError(f"stride must be an int >= 1, got {stride!r}")
    d = depth_m[::stride, ::stride]
    sel = d > 0
    if valid is not None:
        sel &= valid[::stride, ::stride]
    v, u = np.nonzero(sel)
    z = d[v, u].astype(np.float64)
    if stride > 1:
        v, u = v * stride, u * stride
    points: npt.NDArray[np.float64] = np.stack(
        [(u - intrinsics.cx) / intrinsics.fx * z, (v - intrinsics.cy) / intrinsics.fy * z, z]
    )
    return points


def camera_to_world(
    points_c: npt.NDArray[np.float64], T_world_camera: npt.NDArray[np.floating]
) -> npt.NDArray[np.float64]:
    """``R @ p + t`` of float64 points (3, N) under a 4x4 pose, as float64 (3, N).

    Any rigid 4x4 works in place of ``T_world_camera`` (e.g. T_dst_src between two cameras). The pose's
    rigidity is the caller's to check (``check_pose``): this runs per frame on poses already checked.
    Raises ``InputError`` on a points array that is not float64 (3, N) or a pose that is not (4, 4).
    """
    if not isinstance(points_c, np.ndarray):
        raise InputError(f"points_c must be a float64 numpy array (3, N), got {type(points_c).__name__}")
    if points_c.dtype != np.float64 or points_c.ndim != 2 or points_c.shape[0] != 3:
        raise InputError(f"points_c must be float64 of shape (3, N), got {points_c.dtype} {points_c.shape}")
    t = np.asarray(T_world_camera, np.float64)
    if t.shape != (4, 4):
        raise InputError(f"T_world_camera must have shape (4, 4), got {t.shape}")
    points_w: npt.NDArray[np.float64] = t[:3, :3] @ points_c + t[:3, 3:4]
    return points_w


def quat_to_matrix(q: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Rotation matrix of a quaternion (x, y, z, w), normalised first."""
    x, y, z, w = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def slerp(q0: npt.NDArray[np.float64], q1: npt.NDArray[np.float64], a: float) -> npt.NDArray[np.float64]:
    """Spherical interpolation from ``q0`` (a = 0) to ``q1`` (a = 1), the shorter way round."""
    dot = float(np.dot(q0, q1))
    if dot < 0:
        q1, dot = -q1, -dot
    if dot > 0.9995:  # nearly equal: the linear blend is exact enough and avoids 0/0
        q = q0 + a * (q1 - q0)
    else:
        theta = np.arccos(dot)
        q = (np.sin((1 - a) * theta) * q0 + np.sin(a * theta) * q1) / np.sin(theta)
    return np.asarray(q / np.linalg.norm(q), dtype=np.float64)
