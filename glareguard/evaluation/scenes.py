"""Scenes for the evaluation: the simulator's three categories, plus degraded-mode variants.

The simulator (``glareguard.sim``) offers no scene variants in which most of the view is unreliable, so
the degraded-mode table builds them here from the scene primitives and the glare profile (paper,
Discussion C: "near large mirrors, wet reflective floors, or glass facades"):

``mirror``        corridor with a 4 m glass pane 3 cm in front of a side wall and strong specular
                  reflections in it (glass_refl_t 0.1): the pane returns mirror-image depth like a mirror
``wet_floor``     corridor whose epoxy floor is wet: gloss x 2.5 and a third of the specular thresholds
``glass_facade``  glass lobby whose partition is nearly invisible to the IR pattern (see-through 0.95,
                  holes 0.3, strong reflections)

All three also triple the rate of multipath spike blobs (wrong but valid depth), so that most *valid*
pixels are unreliable (the image trigger's ratio counts low-reliability pixels among the valid ones;
the default path trigger looks at the path ahead: docs/degraded-mode.md).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from glareguard.errors import InputError
from glareguard.sim import SCENES, Scene, make_scene
from glareguard.sim.corruption.profile import GlareProfile, glare_profile

DEGRADED_SCENES: tuple[str, ...] = ("mirror", "wet_floor", "glass_facade")
_BASE_CATEGORY = {"mirror": "corridor", "wet_floor": "corridor", "glass_facade": "glass"}


def build_scene(name: str, seed: int, glare: str) -> tuple[Scene, GlareProfile | None]:
    """(scene, glare profile override or None) for a category of ``SCENES`` or of ``DEGRADED_SCENES``."""
    if name in SCENES:
        return make_scene(name, seed), None
    if name not in DEGRADED_SCENES:
        raise InputError(f"unknown scene {name!r}; choose one of {', '.join(SCENES + DEGRADED_SCENES)}")
    base = make_scene(_BASE_CATEGORY[name], seed)
    prof0 = glare_profile(base.category, glare)
    sb = prof0.spike_blobs
    prof = replace(prof0, spike_blobs=replace(sb, rate=3.0 * sb.rate))
    if name == "mirror":
        xmin, _ymin, xmax, _ymax = base.bounds_xy_m
        x0 = xmin + 0.4 * (xmax - xmin)
        pane = np.array([[x0, 0.03, 0.0, x0 + 4.0, 0.042, 2.2]])
        glass = np.concatenate([base.glass.reshape(-1, 6), pane], axis=0)
        scene = replace(base, glass=glass, _occ_cache={})
        return scene, replace(prof, glass_refl_t=0.1, glass_see=0.2)
    if name == "wet_floor":
        return base, replace(
            prof,
            gloss=prof.gloss * 2.5,
            spec_hole_t=prof.spec_hole_t / 3.0,
            spec_mirror_t=prof.spec_mirror_t / 3.0,
        )
    return base, replace(prof, glass_see=0.95, glass_hole=0.3, glass_refl_t=0.15)
