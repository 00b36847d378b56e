"""The numba kernel of one RGF frame: projection, binning, rays, EMA and hysteresis in one pass.

Same rule and same floating-point operations, in the same order, as ``rgf.rgf_numpy`` (the reference);
``tests/unit/fusion/test_kernels.py`` checks that both give identical maps. The per-cell update is the
built-in rule ``rule`` of ``rules.py`` (``rule_step``), or, for ``KERNEL_EXTERNAL``, none: the kernel
then only writes each observed cell's evidence for the caller's rule. Single-threaded on purpose
(``parallel`` off): the services share a small CPU with DRM-Net inference.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import numpy.typing as npt

from glareguard.services.fusion.hysteresis import next_state
from glareguard.services.fusion.raytrace import trace_ray
from glareguard.services.fusion.rules import KERNEL_EXTERNAL, rule_step

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]

# Bits of the per-cell scratch flags.
HAS_MARK = 1
HAS_ENTRY = 2
TARGET_END = 4
TARGET_CLIP = 8
RAY_FREE = 16
# Encoding of out-of-window target cells as one int64: (row + OFFSET) * BASE + (col + OFFSET).
KEY_OFFSET = 1 << 30
KEY_BASE = 1 << 31


@numba.njit(cache=True, nogil=True)
def rgf_frame_kernel(
    depth: F32,
    rel: F32,
    pose: F64,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    range_min: float,
    range_max: float,
    z_lo: float,
    z_hi: float,
    floor_clip_z: float,
    mark_r: float,
    clear_r: float,
    res: float,
    origin_ix: int,
    origin_iy: int,
    gate: float,
    use_weight: bool,
    lam: float,
    t_on: float,
    t_off: float,
    tau_r: float,
    p: F32,
    state: npt.NDArray[np.int8],
    sum_w: F64,
    n_ent: npt.NDArray[np.int32],
    flags: npt.NDArray[np.uint8],
    accepted: F32,
    rule: int,
    evidence_out: F64,
    observed_out: npt.NDArray[np.bool_],
    floor_clears: bool,
) -> tuple[int, int, int]:
    """Update ``p``/``state`` in place; scratch ``sum_w``/``n_ent``/``flags`` must be zero and are left zero.

    ``rule`` is a built-in rule's ``kernel_code``. With ``KERNEL_EXTERNAL`` ``p`` and ``state`` are left
    alone: each cell with evidence gets ``observed_out`` True (it must come in all False) and its E in
    ``evidence_out`` (float64 (rows, cols); other cells untouched). ``floor_clears`` False drops the
    endpoints below the band (no floor hit, no ray). Returns (valid pixels, valid pixels
    with R < tau_r, pixels with R < tau_r).
    """
    h, w = depth.shape
    rows, cols = p.shape
    t00, t01, t02, t03 = pose[0, 0], pose[0, 1], pose[0, 2], pose[0, 3]
    t10, t11, t12, t13 = pose[1, 0], pose[1, 1], pose[1, 2], pose[1, 3]
    t20, t21, t22, t23 = pose[2, 0], pose[2, 1], pose[2, 2], pose[2, 3]
    inv_res = 1.0 / res
    mark_r2 = mark_r * mark_r
    clear_r2 = clear_r * clear_r
    xfs = np.empty(w, np.float64)
    for u in range(w):
        xfs[u] = (u - cx) / fx
    # Ray targets outside the window (rays still cross it), as int64 keys of (row, col).
    far_end = {np.int64(0)}
    far_end.clear()
    far_clip = {np.int64(0)}
    far_clip.clear()
    n_valid = 0
    n_low_valid = 0
    n_low_all = 0
    bwx = np.empty(w, np.float64)
    bwy = np.empty(w, np.float64)
    bwz = np.empty(w, np.float64)
    brng2 = np.empty(w, np.float64)
    bok = np.empty(w, np.bool_)
    for v in range(h):
        yf = (v - cy) / fy
        # Pass 1 (branch-free, vectorisable): gate and world coordinates of the row.
        for u in range(w):
            r_u = rel[v, u]
            d32 = depth[v, u]
            valid = (d32 > 0.0) & (d32 >= range_min) & (d32 <= range_max)
            low = r_u < tau_r
            n_low_all += low
            n_valid += valid
            n_low_valid += valid & low
            ok = valid & (r_u >= gate)
            accepted[v, u] = d32 if ok else np.float32(0.0)
            d = np.float64(d32)
            x = xfs[u] * d
            y = yf * d
            z = d
            bwz[u] = t20 * x + t21 * y + t22 * z + t23
            bwx[u] = t00 * x + t01 * y + t02 * z + t03
            bwy[u] = t10 * x + t11 * y + t12 * z + t13
            brng2[u] = x * x + y * y + z * z
            bok[u] = ok
        # Pass 2: binning and ray targets of the accepted pixels.
        for u in range(w):
            if not bok[u]:
                continue
            wz = bwz[u]
            if wz > z_hi:
                continue
            wx = bwx[u]
            wy = bwy[u]
            rng2 = brng2[u]
            if wz < floor_clip_z and t23 > 0.0:
                # a mirror image below the floor: back along the ray to where it meets the floor
                s = t23 / (t23 - wz)
                wx = t03 + (wx - t03) * s
                wy = t13 + (wy - t13) * s
                wz = 0.0
                rng2 = rng2 * (s * s)
            if wz < z_lo and not floor_clears:
                continue  # Nav2's obstacle layer: points below the band neither mark nor clear
            # cell indices here, for accepted pixels only: float -> int keeps pass 1 vectorisable
            col = math.floor(wx * inv_res) - origin_ix
            row = math.floor(wy * inv_res) - origin_iy
            inside = row >= 0 and row < rows and col >= 0 and col < cols
            if rng2 <= clear_r2:
                if inside:
                    flags[row, col] |= TARGET_END
                else:
                    far_end.add((row + KEY_OFFSET) * KEY_BASE + (col + KEY_OFFSET))
            else:
                scale = clear_r / math.sqrt(rng2)
                px = t03 + (wx - t03) * scale
                py = t13 + (wy - t13) * scale
                tc = math.floor(px * inv_res) - origin_ix
                tr = math.floor(py * inv_res) - origin_iy
                if tr >= 0 and tr < rows and tc >= 0 and tc < cols:
                    flags[tr, tc] |= TARGET_CLIP
                else:
                    far_clip.add((tr + KEY_OFFSET) * KEY_BASE + (tc + KEY_OFFSET))
            if inside:
                if wz >= z_lo:
                    if rng2 <= mark_r2:
                        sum_w[row, col] += np.float64(rel[v, u]) if use_weight else 1.0
                        n_ent[row, col] += 1
                        flags[row, col] |= HAS_MARK
                elif rng2 <= clear_r2:
                    flags[row, col] |= HAS_ENTRY

    cam_c = math.floor(t03 * inv_res) - origin_ix
    cam_r = math.floor(t13 * inv_res) - origin_iy
    for r in range(rows):
        for c in range(cols):
            f = flags[r, c]
            if f & TARGET_END:
                trace_ray(cam_r, cam_c, r, c, False, flags, RAY_FREE)
            elif f & TARGET_CLIP:
                trace_ray(cam_r, cam_c, r, c, True, flags, RAY_FREE)
    for key64 in far_end:
        key = int(key64)
        trace_ray(
            cam_r, cam_c, key // KEY_BASE - KEY_OFFSET, key % KEY_BASE - KEY_OFFSET, False, flags, RAY_FREE
        )
    for key64 in far_clip:
        key = int(key64)
        if key64 not in far_end:
            trace_ray(
                cam_r, cam_c, key // KEY_BASE - KEY_OFFSET, key % KEY_BASE - KEY_OFFSET, True, flags, RAY_FREE
            )

    for r in range(rows):
        for c in range(cols):
            f = flags[r, c]
            if f == 0:
                continue
            if f & HAS_MARK:
                e = sum_w[r, c] / n_ent[r, c]
            elif f & (HAS_ENTRY | RAY_FREE):
                e = 0.0
            else:
                flags[r, c] = 0
                continue
            if rule == KERNEL_EXTERNAL:
                evidence_out[r, c] = e
                observed_out[r, c] = True
            else:
                pn = rule_step(rule, np.float64(p[r, c]), e, lam)
                p[r, c] = pn
                state[r, c] = next_state(float(pn), state[r, c], t_on, t_off)
            sum_w[r, c] = 0.0
            n_ent[r, c] = 0
            flags[r, c] = 0
    return n_valid, n_low_valid, n_low_all
