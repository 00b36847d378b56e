"""The per-pixel corruption kernel: applies every failure mode in physical order.

Order per pixel: what the IR pattern hits first (glass -> see-through / reflection / pane), sunlight
saturation, specular glare on glossy floors, IR-pattern loss (edges, weak returns, grazing floors,
blob holes), multipath / mismatch spikes (disparity offsets), then base stereo noise and quantisation,
and finally the D435's valid range. ``code`` records which mode decided the pixel (``ARTIFACT_NAMES``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from glareguard.sim import materials as M
from glareguard.sim.corruption import profile as P
from glareguard.sim.corruption.glass import glass_return, in_mirror_patch
from glareguard.sim.corruption.holes import edge_hole, grazing_hole, weak_return_hole
from glareguard.sim.corruption.multipath import FB_NATIVE_PX_M, spike_offset
from glareguard.sim.corruption.noise import stereo_depth
from glareguard.sim.corruption.specular import specular_effect
from glareguard.sim.corruption.sunlight import sun_effect
from glareguard.sim.shading import hash01

ARTIFACT_NAMES: tuple[str, ...] = (
    "clean",
    "edge_hole",
    "weak_return_hole",
    "grazing_hole",
    "specular_hole",
    "specular_mirror",
    "glass_see_through",
    "glass_reflection",
    "glass_hole",
    "sun_saturation_hole",
    "sun_speckle_hole",
    "blob_hole",
    "spike",
    "out_of_range",
    "glass_mirror",
)


@njit(cache=True, fastmath=True, error_model="numpy")
def corrupt(
    depth_gt: np.ndarray,
    depth_opaque: np.ndarray,
    depth_mirror: np.ndarray,
    pane_field: np.ndarray,
    material: np.ndarray,
    opaque_material: np.ndarray,
    normal: np.ndarray,
    ray: np.ndarray,
    spec: np.ndarray,
    sun: np.ndarray,
    hole_map: np.ndarray,
    spike_map: np.ndarray,
    spike_values: np.ndarray,
    lf: np.ndarray,
    lf_oy: int,
    lf_ox: int,
    lf2: np.ndarray,
    lf2_oy: int,
    lf2_ox: int,
    gauss: np.ndarray,
    g_oy: int,
    g_ox: int,
    table: np.ndarray,
    params: np.ndarray,
    fb: float,
    seed: int,
    frame: int,
    range_min: float,
    range_max: float,
    out: np.ndarray,
    code: np.ndarray,
) -> None:
    """Write the measured depth ``out`` (float32 m, 0 = hole) and ``code`` (uint8) for one frame."""
    height, width = depth_gt.shape
    gh, gw = gauss.shape
    # Matching error and quantisation are specified in px of the native 848 x 480 stream and scaled to
    # this stream's f b, so a lower-resolution stream has the native depth errors (it stands in for the
    # native stream decimated, as the evaluation's 424 x 240 does); at 848 x 480 the scale is 1.
    s_native = fb / FB_NATIVE_PX_M
    sigma0 = params[P.P_SUBPIX] * s_native
    sun_on = 1.0 if sun.max() > 0.0 else 0.0
    quant = params[P.P_QUANT] * s_native
    for v in range(height):
        for u in range(width):
            z = depth_gt[v, u]
            if z <= 0.0:
                out[v, u] = 0.0
                code[v, u] = 13
                continue
            h1 = hash01(u, v, seed * 31 + frame * 7 + 1)
            h2 = hash01(u, v, seed * 31 + frame * 7 + 2)
            a = lf[v + lf_oy, u + lf_ox]
            b = lf2[v + lf2_oy, u + lf2_ox]
            m = opaque_material[v, u]
            glossy = table[m, M.GLOSSY]
            sigma = sigma0
            c = 0
            zs = z
            # 1. Glass first: the pattern passes through or reflects.
            if material[v, u] == M.GLASS:
                zs = glass_return(
                    z,
                    depth_opaque[v, u],
                    depth_mirror[v, u],
                    spec[v, u],
                    a,
                    b,
                    params[P.P_GLASS_SEE],
                    params[P.P_GLASS_HOLE],
                    params[P.P_GLASS_REFL],
                    pane_field[v, u],
                    params[P.P_GLASS_MIRROR],
                    params[P.P_GLASS_REACH],
                    params[P.P_GLASS_GAP],
                )
                if zs == 0.0:
                    c = 8
                elif zs == depth_mirror[v, u] and zs != z:
                    # a mirroring patch of the pane (world-fixed images) or a glint (moves with the view)
                    in_patch = in_mirror_patch(
                        z, zs, pane_field[v, u], params[P.P_GLASS_MIRROR], params[P.P_GLASS_REACH]
                    )
                    c = 14 if in_patch else 7
                elif zs != z:
                    c = 6
                glossy = 0.0
            elif m == M.WINDOW:
                # A window is glass to the outdoors: the pattern leaves (no return) or the sky saturates it.
                zs = glass_return(
                    z, 0.0, 0.0, 0.0, a, b, params[P.P_GLASS_SEE], params[P.P_GLASS_HOLE],
                    1e30, 1.0, 0.0, 0.0, 1e30,
                )  # fmt: skip
                if zs == 0.0:
                    c = 9 if params[P.P_SUN_HOLE] < 1e3 and sun_on > 0.0 else 8
            if c == 0 and zs == z:
                # 2. Sunlight saturation and speckle.
                se = sun_effect(sun[v, u], b, params[P.P_SUN_HOLE], params[P.P_SPECKLE], h1)
                if se == 1:
                    c = 9
                elif se == 2:
                    c = 10
                elif se == 3:
                    sigma = sigma0 * params[P.P_SUN_SIGMA]
                # 3. Specular glare on glossy surfaces.
                if c == 0 and glossy > 0.5:
                    sp = specular_effect(spec[v, u], a, params[P.P_SPEC_HOLE], params[P.P_SPEC_MIRROR])
                    if sp == 1:
                        c = 4
                    elif sp == 2 and depth_mirror[v, u] > 0.0:
                        c = 5
                        zs = depth_mirror[v, u]
                # 4. IR-pattern loss.
                if c == 0:
                    cos_inc = abs(
                        ray[v, u, 0] * normal[v, u, 0]
                        + ray[v, u, 1] * normal[v, u, 1]
                        + ray[v, u, 2] * normal[v, u, 2]
                    )
                    if edge_hole(depth_gt, v, u, z, params[P.P_EDGE], h2):
                        c = 1
                    elif weak_return_hole(z, table[m, M.IR_ALBEDO], params[P.P_DARK], params[P.P_FAR], b, h2):
                        c = 2
                    elif grazing_hole(cos_inc, glossy, params[P.P_GRAZE], a):
                        c = 3
            if c == 0 and hole_map[v, u] >= 0:
                c = 11
            if c in (4, 1, 2, 3, 8, 9, 10, 11):
                out[v, u] = 0.0
                code[v, u] = c
                continue
            # 5. Spikes: disparity offsets over coherent blobs.
            off = 0.0
            k = spike_map[v, u]
            if k >= 0:
                off = spike_offset(
                    spike_values[k],
                    glossy,
                    b,
                    fb / zs,
                    params[P.P_SPIKE_EXP],
                    params[P.P_GLOSSY_GAIN],
                    fb,
                    params[P.P_MAX_OFFSET],
                )
                if c == 0:
                    c = 12
            # 6. Base noise and quantisation, then the valid range.
            n = gauss[(v + g_oy) % gh, (u + g_ox) % gw]
            zm = stereo_depth(zs, fb, off, sigma, n, quant)
            if zm < range_min or zm > range_max:
                out[v, u] = 0.0
                code[v, u] = 13 if c == 0 else c
                continue
            out[v, u] = zm
            code[v, u] = c
