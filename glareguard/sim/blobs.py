"""Spatially coherent artifact blobs in image space: heavy-tailed sizes, lifetimes of several frames,
slow drift.

A stereo matcher fails over *regions*: a lost IR pattern or a mismatched correspondence spans a
matching window and its neighbours, and the same failure persists while the viewpoint changes little.
So artifacts are ellipses with a Pareto-distributed radius (many small, a few large), ragged edges
from a fixed noise texture, a lifetime drawn around ``mean_life`` frames during which they grow and
shrink, and a slow drift in the image. Being anchored to the image rather than the world, they move
with the viewpoint: a world point is hit by them only for a few frames, so multi-view consistency
rejects them while a 5x5 median (blobs wider than 5 px survive) and a 2-of-4 temporal persistence
filter (they last longer than 4 frames) keep most of them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from numba import njit


@dataclass(frozen=True)
class BlobParams:
    """Process parameters; ``rate`` is the number of new blobs per frame."""

    rate: float
    mean_life: float = 10.0
    r_min_px: float = 3.0
    r_max_px: float = 120.0
    alpha: float = 1.6  # Pareto tail exponent of the radius (smaller = heavier tail)
    drift_px: float = 0.8  # std of the per-frame drift velocity
    p_positive: float = 0.6  # share of blobs with a positive value (spikes: too-short depth)
    value_scale: float = 1.0  # median |value|
    value_sigma: float = 0.8  # log-normal spread of |value|


class BlobField:
    """The live blobs of one sequence; ``step`` advances a frame, ``render`` draws the id map."""

    def __init__(self, params: BlobParams, width: int, height: int, rng: np.random.Generator) -> None:
        self.p = params
        self.width, self.height = width, height
        self.rng = rng
        self.state = np.zeros((0, 10), np.float64)  # u, v, a, b, theta, age, life, value, vu, vv
        # Populate a steady state so the first frame already has artifacts of all ages.
        n0 = rng.poisson(params.rate * params.mean_life)
        self._spawn(n0, random_age=True)

    def _spawn(self, n: int, random_age: bool) -> None:
        if n <= 0:
            return
        p, rng = self.p, self.rng
        scale = min(self.width, self.height) / 480.0  # sizes are specified for a 480-row image
        r = p.r_min_px * scale * rng.uniform(0.0, 1.0, n) ** (-1.0 / p.alpha)
        r = np.minimum(r, p.r_max_px * scale)
        aspect = rng.uniform(0.5, 1.0, n)
        life = 1.0 + rng.exponential(p.mean_life, n)
        age = rng.uniform(0.0, life) if random_age else np.zeros(n)
        sign = np.where(rng.uniform(size=n) < p.p_positive, 1.0, -1.0)
        value = sign * p.value_scale * np.exp(p.value_sigma * rng.standard_normal(n))
        new = np.column_stack(
            [
                rng.uniform(0, self.width, n),
                rng.uniform(0, self.height, n),
                r,
                r * aspect,
                rng.uniform(0, np.pi, n),
                age,
                life,
                value,
                rng.normal(0, p.drift_px * scale, n),
                rng.normal(0, p.drift_px * scale, n),
            ]
        )
        self.state = np.concatenate([self.state, new], axis=0)

    def step(self, dt: float = 1.0) -> None:
        """Advance ``dt`` steps (0..1; 1 = one frame): ages, drift and births all scale with it, so the
        steady state (rate x mean life blobs) is the same at any ``dt``; ``dt`` 0 freezes every blob."""
        s = self.state
        s[:, 5] += dt
        s[:, 0] += s[:, 8] * dt
        s[:, 1] += s[:, 9] * dt
        self.state = s[s[:, 5] < s[:, 6]]
        self._spawn(int(self.rng.poisson(self.p.rate * dt)), random_age=False)

    def render(self, texture: npt.NDArray[np.float32], out: npt.NDArray[np.int32]) -> None:
        """Write into ``out`` (H, W) int32 the index of the blob covering each pixel, -1 for none."""
        _render(self.state, texture, out)

    @property
    def values(self) -> npt.NDArray[np.float64]:
        return np.ascontiguousarray(self.state[:, 7])


@njit(cache=True, fastmath=True)
def _render(state: np.ndarray, tex: np.ndarray, out: np.ndarray) -> None:
    height, width = out.shape
    out[:, :] = -1
    for k in range(state.shape[0]):
        u0, v0, a, b, th, age, life = (
            state[k, 0],
            state[k, 1],
            state[k, 2],
            state[k, 3],
            state[k, 4],
            state[k, 5],
            state[k, 6],
        )
        grow = np.sqrt(np.sin(np.pi * min(max((age + 0.5) / life, 0.0), 1.0)))  # grow in, shrink out
        a *= grow
        b *= grow
        if a < 0.7:
            continue
        c, s = np.cos(th), np.sin(th)
        ext = a * 1.3
        for v in range(max(int(v0 - ext), 0), min(int(v0 + ext) + 1, height)):
            for u in range(max(int(u0 - ext), 0), min(int(u0 + ext) + 1, width)):
                du, dv = u - u0, v - v0
                x = (c * du + s * dv) / a
                y = (-s * du + c * dv) / b
                edge = 1.0 + 0.6 * (tex[v, u] - 0.5)
                if x * x + y * y < edge * edge:
                    out[v, u] = k


def value_noise(
    width: int, height: int, cell_px: float, rng: np.random.Generator, uniform: bool = False
) -> npt.NDArray[np.float32]:
    """A smooth random field in [0, 1] of shape (height, width): bilinear value noise, two octaves.

    With ``uniform`` the values are replaced by their ranks, so the field is uniform on [0, 1] and
    ``field < p`` covers a share p of the image in smooth, coherent patches."""
    out = np.zeros((height, width), np.float64)
    for octave, weight in ((1.0, 0.65), (0.5, 0.35)):
        cp = max(cell_px * octave, 2.0)
        gh, gw = int(np.ceil(height / cp)) + 2, int(np.ceil(width / cp)) + 2
        grid = rng.uniform(0.0, 1.0, (gh, gw))
        ys = np.arange(height) / cp
        xs = np.arange(width) / cp
        y0, x0 = np.floor(ys).astype(int), np.floor(xs).astype(int)
        fy, fx = (ys - y0)[:, None], (xs - x0)[None, :]
        fy, fx = fy * fy * (3 - 2 * fy), fx * fx * (3 - 2 * fx)
        g00 = grid[np.ix_(y0, x0)]
        g01 = grid[np.ix_(y0, x0 + 1)]
        g10 = grid[np.ix_(y0 + 1, x0)]
        g11 = grid[np.ix_(y0 + 1, x0 + 1)]
        out += weight * ((g00 * (1 - fx) + g01 * fx) * (1 - fy) + (g10 * (1 - fx) + g11 * fx) * fy)
    if uniform:
        ranks = np.empty(out.size, np.float64)
        ranks[np.argsort(out, axis=None)] = np.arange(out.size) / out.size
        return ranks.reshape(out.shape).astype(np.float32)
    return out.astype(np.float32)
