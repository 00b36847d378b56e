"""RGB shading of ray-cast hits, and the glare cue fields the corruption models read.

Phong-style model: ambient + diffuse from ceiling LEDs and windows + specular lobes of the same lights
around the *mirror direction of the view ray*, so highlights are reflections of the lights and move with
the viewpoint. Sun light enters only through windows (a shadow ray against the window panels), drawing
bright patches on floors and walls. Glass is drawn as a faint tint of what lies behind plus a Fresnel
reflection and the lights' glints on the pane.

Besides ``rgb`` the kernel writes two cue fields (float32, (H, W)):
``spec``  specular radiance reaching the camera from the first surface (the glare the IR camera sees too)
``sun``   direct sun irradiance on the opaque surface (0 outside sun patches)
"""

from __future__ import annotations

import numpy as np
from numba import njit

from glareguard.sim import materials as M


@njit(cache=True, fastmath=True, inline="always")
def hash01(a: int, b: int, c: int) -> float:
    """Deterministic integer hash of three ints to [0, 1)."""
    h = (a * 374761393 + b * 668265263 + c * 2147483647) & 0xFFFFFFFF
    h = ((h ^ (h >> 13)) * 1274126177) & 0xFFFFFFFF
    h = h ^ (h >> 16)
    return (h & 0xFFFFFF) / 16777216.0


@njit(cache=True, fastmath=True, inline="always")
def _fsin(x: float) -> float:
    """Parabolic sine (max error ~5 %): textures need the shape, not libm's accuracy, at a lower cost."""
    x = x - 6.283185307179586 * np.floor((x + 3.141592653589793) / 6.283185307179586)
    return 1.2732395447351628 * x - 0.40528473456935109 * x * abs(x)


@njit(cache=True, fastmath=True, inline="always")
def _albedo(
    mat: int, px: float, py: float, pz: float, nz: float, table: np.ndarray, seed: int
) -> tuple[float, float, float]:
    r, g, b = table[mat, M.R], table[mat, M.G], table[mat, M.B]
    tex = int(table[mat, M.TEXTURE])
    if tex == 1:  # square tiles with grout lines and per-tile tone
        s = 0.6
        fu, fv = px / s, py / s
        iu, iv = np.floor(fu), np.floor(fv)
        if fu - iu < 0.02 or fv - iv < 0.02:
            return r * 0.55, g * 0.55, b * 0.55
        k = 0.9 + 0.2 * hash01(int(iu) + 7919, int(iv) + 104729, seed)
        return r * k, g * k, b * (k * 0.98)
    if tex == 2:  # epoxy: fine speckle and slow swirls
        k = 0.92 + 0.16 * hash01(int(np.floor(px * 80.0)), int(np.floor(py * 80.0)), seed)
        k *= 1.0 + 0.06 * _fsin(px * 1.3 + _fsin(py * 2.1)) * _fsin(py * 0.7 + 1.5707963)
        return r * k, g * k, b * k
    if tex == 3:  # wood grain
        k = 0.85 + 0.15 * _fsin((px + py) * 35.0 + 3.0 * _fsin(pz * 4.0))
        return r * k, g * k, b * k
    if tex == 4:  # carton: blotchy
        k = 0.9 + 0.1 * hash01(int(np.floor(px * 20.0)), int(np.floor((py + pz) * 20.0)), seed)
        return r * k, g * k, b * k
    if tex == 5:  # cloth: cloudy blotches a few cm across over a fine weave
        k = 0.78 + 0.22 * _fsin(px * 23.0 + 2.0 * _fsin(py * 17.0)) * _fsin(
            py * 19.0 + 1.7 * _fsin(px * 13.0)
        )
        k += 0.06 * hash01(int(np.floor(px * 400.0)), int(np.floor(py * 400.0)), seed)
        return r * k, g * k, b * k
    return r, g, b


@njit(cache=True, fastmath=True, inline="always")
def _through_window(
    px: float, py: float, pz: float, sx: float, sy: float, sz: float, windows: np.ndarray
) -> bool:
    """True when the ray from p towards the sun leaves through a window panel."""
    for k in range(windows.shape[0]):
        t0, t1 = -1e30, 1e30
        ok = True
        for a in range(3):
            oa = px if a == 0 else (py if a == 1 else pz)
            da = sx if a == 0 else (sy if a == 1 else sz)
            lo, hi = windows[k, a] - 0.02, windows[k, a + 3] + 0.02
            if abs(da) < 1e-12:
                if oa < lo or oa > hi:
                    ok = False
                    break
                continue
            ta, tb = (lo - oa) / da, (hi - oa) / da
            if ta > tb:
                ta, tb = tb, ta
            t0, t1 = max(t0, ta), min(t1, tb)
            if t0 > t1:
                ok = False
                break
        if ok and t1 > 0.0:
            return True
    return False


@njit(cache=True, fastmath=True, inline="always")
def _lights(
    px: float,
    py: float,
    pz: float,
    nx: float,
    ny: float,
    nz: float,
    rx: float,
    ry: float,
    rz: float,
    ks: float,
    shin: float,
    lights: np.ndarray,
    led: float,
    windows: np.ndarray,
    win: float,
) -> tuple[float, float]:
    """(diffuse irradiance, specular radiance along mirror direction r) from LEDs and windows."""
    diff, spec = 0.0, 0.0
    # Below these cosines a lobe contributes < 0.3 %: skip the pow (it dominates the cost).
    cut = 0.003 ** (1.0 / shin) if ks > 0.0 else 2.0
    cut_w = 0.003 ** (4.0 / shin) if ks > 0.0 else 2.0
    for i in range(lights.shape[0]):
        lx, ly, lz = lights[i, 0] - px, lights[i, 1] - py, lights[i, 2] - pz
        d2 = lx * lx + ly * ly + lz * lz
        d = np.sqrt(d2)
        lx, ly, lz = lx / d, ly / d, lz / d
        emit = max(lz, 0.0)  # LEDs face down: emission falls off with the angle from the nadir
        ndl = nx * lx + ny * ly + nz * lz
        if ndl > 0.0:
            diff += led * emit * ndl / (1.0 + 0.12 * d2)
            rdl = rx * lx + ry * ly + rz * lz
            if rdl > cut:
                spec += ks * led * emit * rdl**shin * 3.0 / (1.0 + 0.02 * d2)
    for k in range(windows.shape[0]):
        wx = 0.5 * (windows[k, 0] + windows[k, 3]) - px
        wy = 0.5 * (windows[k, 1] + windows[k, 4]) - py
        wz = 0.5 * (windows[k, 2] + windows[k, 5]) - pz
        d2 = wx * wx + wy * wy + wz * wz
        d = np.sqrt(d2)
        wx, wy, wz = wx / d, wy / d, wz / d
        ndl = nx * wx + ny * wy + nz * wz
        if ndl > 0.0:
            diff += win * ndl / (1.0 + 0.08 * d2)
            rdl = rx * wx + ry * wy + rz * wz
            if rdl > cut_w:
                # Windows are large: a broader lobe than the LEDs.
                spec += ks * win * rdl ** (shin * 0.25) * 1.5 / (1.0 + 0.02 * d2)
    return diff, spec


@njit(cache=True, fastmath=True, error_model="numpy")
def shade(
    o: np.ndarray,
    zaxis: np.ndarray,
    depth_gt: np.ndarray,
    depth_opaque: np.ndarray,
    material: np.ndarray,
    opaque_material: np.ndarray,
    point: np.ndarray,
    normal: np.ndarray,
    glass_normal: np.ndarray,
    ray: np.ndarray,
    table: np.ndarray,
    lights: np.ndarray,
    windows: np.ndarray,
    sun_dir: np.ndarray,
    led: float,
    win: float,
    sun: float,
    gloss: float,
    ambient: float,
    glass_wall: float,
    exposure: float,
    seed: int,
    frame: int,
    rgb: np.ndarray,
    spec_out: np.ndarray,
    sun_out: np.ndarray,
    lum_out: np.ndarray,
) -> None:
    """Write ``rgb`` uint8 (H, W, 3) and the cue fields ``spec_out`` / ``sun_out`` (float32, (H, W)).

    ``glass_wall`` > 0 shades glass as hollow bottles: what lies behind is darkened by
    ``exp(-glass_wall (1 / cos i - 1))`` (walls crossed at a slant near the silhouette), under a haze
    of the lit room and with a dark rim line: the cues that make a real bottle visible. 0 for panes.

    ``lum_out[0]`` receives the mean linear luminance (clipped at 2 per pixel so highlights do not
    dominate): the auto-exposure of the next frame is derived from it."""
    lum_sum = 0.0
    height, width = depth_gt.shape
    gamma_lut = (np.arange(4096) / 1023.0) ** (1.0 / 2.2)
    bh, bw = (height + 1) // 2, (width + 1) // 2
    blk_m = np.full((bh, bw), -9, np.int64)
    blk_z = np.zeros((bh, bw))
    blk_n = np.zeros((bh, bw, 3))
    blk_diff = np.zeros((bh, bw))
    blk_spec = np.zeros((bh, bw))
    blk_sun = np.zeros((bh, bw))
    sx, sy, sz = sun_dir[0], sun_dir[1], sun_dir[2]
    for v in range(height):
        for u in range(width):
            m0 = material[v, u]
            rdx, rdy, rdz = ray[v, u, 0], ray[v, u, 1], ray[v, u, 2]
            cr, cg, cb = 0.0, 0.0, 0.0
            spec_first, sun_val = 0.0, 0.0
            if m0 < 0:
                cr, cg, cb = 0.05, 0.05, 0.05
            else:
                m = opaque_material[v, u]
                px, py, pz = point[v, u, 0], point[v, u, 1], point[v, u, 2]
                nx, ny, nz = normal[v, u, 0], normal[v, u, 1], normal[v, u, 2]
                if m == M.WINDOW:
                    cr, cg, cb = 1.3, 1.4, 1.5  # bright sky: clips to white
                    if sun > 0.0:
                        cr, cg, cb = cr + sun, cg + sun, cb + sun * 0.9
                else:
                    ar, ag, ab = _albedo(m, px, py, pz, nz, table, seed)
                    ks = table[m, M.KS]
                    if table[m, M.GLOSSY] > 0.5:
                        ks *= gloss
                    shin = table[m, M.SHININESS]
                    dot = rdx * nx + rdy * ny + rdz * nz
                    rx, ry, rz = rdx - 2 * dot * nx, rdy - 2 * dot * ny, rdz - 2 * dot * nz
                    # Lighting is smooth: a pixel reuses the lighting of its 2x2 block's anchor (top-left)
                    # when it lies on the same surface; edges and anchors are computed exactly.
                    bi, bj = v >> 1, u >> 1
                    zo = depth_opaque[v, u]
                    if (
                        ((v | u) & 1) == 1
                        and blk_m[bi, bj] == m
                        and abs(zo - blk_z[bi, bj]) < 0.03 * zo
                        and nx * blk_n[bi, bj, 0] + ny * blk_n[bi, bj, 1] + nz * blk_n[bi, bj, 2] > 0.995
                    ):
                        diff, spec, sun_val = blk_diff[bi, bj], blk_spec[bi, bj], blk_sun[bi, bj]
                    else:
                        diff, spec = _lights(
                            px, py, pz, nx, ny, nz, rx, ry, rz, ks, shin, lights, led, windows, win
                        )
                        if sun > 0.0:
                            nds = nx * sx + ny * sy + nz * sz
                            if nds > 0.0 and _through_window(px, py, pz, sx, sy, sz, windows):
                                sun_val = sun * nds
                                diff += sun_val
                                rds = rx * sx + ry * sy + rz * sz
                                if rds > 0.0:
                                    spec += ks * sun * rds ** (shin * 0.5) * 4.0
                        if ((v | u) & 1) == 0:
                            blk_m[bi, bj] = m
                            blk_z[bi, bj] = zo
                            blk_n[bi, bj, 0], blk_n[bi, bj, 1], blk_n[bi, bj, 2] = nx, ny, nz
                            blk_diff[bi, bj], blk_spec[bi, bj], blk_sun[bi, bj] = diff, spec, sun_val
                    cr = ar * (ambient + diff) + spec
                    cg = ag * (ambient + diff) + spec
                    cb = ab * (ambient + diff) * (0.97 if sun_val > 0.0 else 1.0) + spec
                    if sun_val > 0.0:  # warm sunlight
                        cr += ar * sun_val * 0.15
                    spec_first = spec
                if m0 == M.GLASS:
                    gx, gy, gz = glass_normal[v, u, 0], glass_normal[v, u, 1], glass_normal[v, u, 2]
                    dot = rdx * gx + rdy * gy + rdz * gz
                    rx, ry, rz = rdx - 2 * dot * gx, rdy - 2 * dot * gy, rdz - 2 * dot * gz
                    scale = depth_gt[v, u] / (rdx * zaxis[0] + rdy * zaxis[1] + rdz * zaxis[2])
                    qx, qy, qz = o[0] + rdx * scale, o[1] + rdy * scale, o[2] + rdz * scale
                    if dot > 0.0:
                        gx, gy, gz = -gx, -gy, -gz
                    _, gspec = _lights(
                        qx,
                        qy,
                        qz,
                        gx,
                        gy,
                        gz,
                        rx,
                        ry,
                        rz,
                        table[M.GLASS, M.KS] * gloss,
                        table[M.GLASS, M.SHININESS],
                        lights,
                        led,
                        windows,
                        win,
                    )
                    cosi = abs(dot)
                    fres = 0.04 + 0.96 * (1.0 - cosi) ** 5
                    env = 0.45 * (ambient + 0.5 * win)
                    if glass_wall > 0.0:
                        # A hollow bottle has four surfaces (a haze of the bright room over what lies
                        # behind), walls crossed at a slant near its silhouette, and a thin dark line
                        # where the rim refracts the view away from the lights.
                        wall = np.exp(-glass_wall * (1.0 / max(cosi, 0.05) - 1.0))
                        if cosi < 0.12:
                            wall *= 0.3
                        cr, cg, cb = cr * wall, cg * wall, cb * wall
                        fres = 0.12 + 0.88 * (1.0 - cosi) ** 5
                        env = 0.5 * (ambient + led + win) * (0.35 if cosi < 0.12 else 1.0)
                    tr, tg, tb = table[M.GLASS, M.R], table[M.GLASS, M.G], table[M.GLASS, M.B]
                    cr = cr * tr * (1.0 - fres) + fres * env + gspec
                    cg = cg * tg * (1.0 - fres) + fres * env * 1.02 + gspec
                    cb = cb * tb * (1.0 - fres) + fres * env * 1.05 + gspec
                    spec_first = gspec + fres * env
            spec_out[v, u] = spec_first
            sun_out[v, u] = sun_val
            lum = (cr + cg + cb) / 3.0
            lum_sum += lum if lum < 2.0 else 2.0
            # Exposure, gamma, sensor noise, clipping.
            nse = (hash01(u, v, seed * 7919 + frame) - 0.5) * 0.03
            for c in range(3):
                val = cr if c == 0 else (cg if c == 1 else cb)
                li = int(val * exposure * 1023.0)
                li = 0 if li < 0 else (4095 if li > 4095 else li)
                q = int((gamma_lut[li] + nse) * 255.0 + 0.5)
                rgb[v, u, c] = 255 if q > 255 else (0 if q < 0 else q)
    lum_out[0] = lum_sum / (height * width)
