"""Glare profiles: the per-level, per-scene parameters of the lighting and the corruption models.

A profile is a frozen dataclass; ``as_array`` packs the per-pixel parameters into the float64 vector
the numba kernel indexes with the ``P_*`` constants. The values were calibrated with
``glareguard sim stats`` against Table III of the paper (see docs/simulator.md for the table).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
import numpy.typing as npt

from glareguard.errors import InputError
from glareguard.sim.blobs import BlobParams

GLARE_LEVELS: tuple[str, ...] = ("L0", "L1", "L2")

(
    P_SUBPIX,
    P_QUANT,
    P_EDGE,
    P_DARK,
    P_SPEC_HOLE,
    P_SPEC_MIRROR,
    P_GRAZE,
    P_GLASS_SEE,
    P_GLASS_HOLE,
    P_GLASS_REFL,
    P_SUN_HOLE,
    P_SPECKLE,
    P_SUN_SIGMA,
    P_FAR,
    P_SPIKE_EXP,
    P_GLOSSY_GAIN,
    P_MAX_OFFSET,
    P_GLASS_MIRROR,
    P_GLASS_REACH,
    P_GLASS_GAP,
    N_PARAMS,
) = range(21)


@dataclass(frozen=True)
class GlareProfile:
    """Lighting and corruption parameters of one (scene, level)."""

    # Lighting (RGB and the cue fields).
    led: float = 0.8  # ceiling LED intensity
    window: float = 0.4  # window (sky) light intensity
    sun: float = 0.0  # direct sun through windows
    gloss: float = 0.3  # multiplier of the glossy materials' specular strength (polish, wetness)
    ambient: float = 0.35
    glass_wall: float = 0.0  # darkening of the view through glass at slant incidence (shading.py)
    # Base noise (noise.py).
    subpixel: float = 0.08  # stereo matching RMS error in px
    quant_px: float = 1.0 / 32.0  # disparity quantisation step
    # IR-pattern loss (holes.py).
    edge_p: float = 0.5
    dark_p: float = 0.05
    far_p: float = 0.1  # coherent dropout of faint far patterns (share ~ far_p * 10 (z/10)^6)
    graze_cos: float = 0.0
    # Specular glare (specular.py): thresholds on the modulated specular radiance.
    spec_hole_t: float = 9.0
    spec_mirror_t: float = 5.0
    # Glass (glass.py).
    glass_see: float = 0.05
    glass_hole: float = 0.05
    glass_refl_t: float = 9.0
    glass_mirror: float = 0.0  # pane-field threshold: the share of pane area that mirrors the room
    glass_mirror_reach_m: float = 2.5  # mirror images at most this much deeper than the pane
    glass_gap_m: float = 1e30  # see-through only this close behind curved glass, else a hole (glass.py)
    # Sunlight (sunlight.py).
    sun_hole_t: float = 9.0
    speckle_p: float = 0.0
    sun_sigma: float = 1.0
    glossy_gain: float = 1.3  # too-short offsets on glossy floors are this much larger (multipath.py)
    spike_exponent: float = 0.0  # spike offset ~ (disparity / 10 px) ** exponent (multipath.py)
    max_offset_px: float = 8.0  # bound on |spike offset| in native 848 px (multipath.py)
    # Image-space artifact processes (multipath.py, holes.py).
    spike_blobs: BlobParams = field(default_factory=lambda: BlobParams(rate=0.05, value_scale=2.0))
    hole_blobs: BlobParams = field(default_factory=lambda: BlobParams(rate=0.05))
    # What ages the blobs and moves the modulation fields: "frames" (one step per rendered frame) or
    # "view" (one step per view_step_m of travel or view_step_deg of turn since the last frame, at most
    # one: a camera at rest keeps its artifacts, as a real one looking at the same glare does). The
    # sensor's own noise changes every frame either way. Defaults: the evaluation's 0.2 s step at
    # 0.5 m/s and 0.8 rad/s, where both clocks agree.
    artifact_clock: Literal["frames", "view"] = "frames"
    view_step_m: float = 0.1
    view_step_deg: float = 9.2

    def as_array(self) -> npt.NDArray[np.float64]:
        a = np.zeros(N_PARAMS, np.float64)
        a[P_SUBPIX], a[P_QUANT], a[P_EDGE], a[P_DARK] = self.subpixel, self.quant_px, self.edge_p, self.dark_p
        a[P_SPEC_HOLE], a[P_SPEC_MIRROR], a[P_GRAZE] = self.spec_hole_t, self.spec_mirror_t, self.graze_cos
        a[P_GLASS_SEE], a[P_GLASS_HOLE], a[P_GLASS_REFL] = self.glass_see, self.glass_hole, self.glass_refl_t
        a[P_SUN_HOLE], a[P_SPECKLE], a[P_SUN_SIGMA] = self.sun_hole_t, self.speckle_p, self.sun_sigma
        a[P_FAR] = self.far_p
        a[P_SPIKE_EXP] = self.spike_exponent
        a[P_GLOSSY_GAIN] = self.glossy_gain
        a[P_MAX_OFFSET] = self.max_offset_px
        a[P_GLASS_MIRROR], a[P_GLASS_REACH] = self.glass_mirror, self.glass_mirror_reach_m
        a[P_GLASS_GAP] = self.glass_gap_m
        return a


_BASE: dict[str, GlareProfile] = {
    "L0": GlareProfile(
        glossy_gain=1.0,
        subpixel=0.03,
        far_p=0.08,
        dark_p=0.01,
        edge_p=0.3,
        glass_see=0.0,
        glass_hole=0.02,
        glass_refl_t=1e9,
        spike_exponent=1.0,
        spike_blobs=BlobParams(
            rate=0.55,
            mean_life=8.0,
            r_min_px=10.0,
            r_max_px=40.0,
            alpha=2.0,
            value_scale=0.62,
            value_sigma=0.1,
        ),
        hole_blobs=BlobParams(rate=0.05, mean_life=8.0, r_min_px=2.0, r_max_px=40.0),
    ),
    "L1": GlareProfile(
        glossy_gain=2.5,
        led=1.0,
        window=0.7,
        sun=0.8,
        gloss=1.0,
        subpixel=0.05,
        far_p=0.2,
        edge_p=0.6,
        dark_p=0.1,
        graze_cos=0.08,
        spec_hole_t=0.8,
        spec_mirror_t=0.8,
        glass_see=0.0,
        glass_hole=0.35,
        glass_refl_t=1e9,
        sun_hole_t=0.65,
        speckle_p=0.15,
        sun_sigma=3.0,
        spike_exponent=1.0,
        spike_blobs=BlobParams(
            rate=6.5,
            mean_life=9.0,
            r_min_px=12.0,
            alpha=1.8,
            p_positive=0.85,
            value_scale=0.8,
            value_sigma=0.9,
        ),
        hole_blobs=BlobParams(rate=4.0, mean_life=9.0, r_min_px=12.0, alpha=1.8),
    ),
    "L2": GlareProfile(
        glossy_gain=1.5,
        led=1.3,
        window=1.0,
        sun=1.6,
        gloss=1.8,
        subpixel=0.08,
        far_p=0.35,
        edge_p=0.8,
        dark_p=0.3,
        graze_cos=0.16,
        spec_hole_t=0.4,
        spec_mirror_t=0.37,
        glass_see=0.05,
        glass_hole=0.35,
        glass_refl_t=4.0,
        glass_mirror=0.3,
        sun_hole_t=0.25,
        speckle_p=0.3,
        sun_sigma=6.0,
        # Severe glare: wrong-dot matches across the disparity search, a constant offset in pixels
        # (depth error growing with z^2, so far surfaces fold into the free space in front of them),
        # over fewer, larger regions than at L1.
        spike_exponent=0.0,
        spike_blobs=BlobParams(
            rate=9.0,
            mean_life=10.0,
            r_min_px=28.0,
            alpha=1.8,
            p_positive=0.85,
            value_scale=3.5,
            value_sigma=1.0,
        ),
        hole_blobs=BlobParams(rate=8.0, mean_life=10.0, r_min_px=14.0, alpha=1.8),
    ),
}

# Per-scene adjustments at L0 only: the three room shapes have different depth distributions (deep
# lobby, long corridor, small room), and at L0 the base noise and far-range dropout dominate the error
# budget. At L1/L2 every scene uses the same parameters; each category's dominant failure mode
# (multipath / glass / sun, paper IV.B) comes from its geometry, materials and lighting.
_SCENE_TWEAKS: dict[tuple[str, str], dict[str, object]] = {
    # The lobby is deep (10-13 m): its far wall dominates the base-noise RMSE.
    ("glass", "L0"): {"subpixel": 0.025, "far_p": 0.06},
    ("corridor", "L0"): {"far_p": 0.06},
    # The sunlit room is small and bright: fewer far or dark pixels, so weak returns are tuned up.
    ("window", "L0"): {"dark_p": 0.06, "edge_p": 0.6},
}


# Table-top training scenes (``glareguard.sim.tabletop``): at 0.5-0.9 m a bottle's hollow glass
# transmits the pattern where the cloth is close behind it (see-through depth a few cm too far, low on
# a bottle and on lying ones) and loses it where the cloth is far behind (holes on the upper part), as
# the real D435 frames of transparent objects show, at every level; no room-scale mirror images.
_TABLETOP: dict[str, object] = {
    "glass_see": 0.85,
    "glass_hole": 0.1,
    "glass_mirror": 0.0,
    "glass_gap_m": 0.08,
    "glass_wall": 0.3,
}


def glare_profile(scene: str, level: str) -> GlareProfile:
    """The profile of ``scene`` at ``level`` (L0, L1, L2)."""
    if level not in GLARE_LEVELS:
        raise InputError(f"unknown glare level {level!r}; choose one of {', '.join(GLARE_LEVELS)}")
    prof = _BASE[level]
    if scene == "tabletop":
        return replace(prof, **_TABLETOP)  # type: ignore[arg-type]
    tweak = _SCENE_TWEAKS.get((scene, level))
    return replace(prof, **tweak) if tweak else prof  # type: ignore[arg-type]
