"""Corruption models of active stereo under glare, one module per failure mode.

``noise`` (D435 base noise), ``holes`` (IR-pattern loss), ``specular`` (glare on polished floors),
``multipath`` (spikes), ``glass`` (see-through and reflections), ``sunlight`` (saturation, speckle);
``apply`` combines them per pixel and ``profile`` holds the calibrated per-level parameters.
"""

from glareguard.sim.corruption.apply import ARTIFACT_NAMES
from glareguard.sim.corruption.profile import GLARE_LEVELS, GlareProfile, glare_profile

__all__ = ["ARTIFACT_NAMES", "GLARE_LEVELS", "GlareProfile", "glare_profile"]
