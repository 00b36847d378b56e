"""Named variants of the RGF rule, kept importable for older call sites.

The variants are update rules now (``services/fusion/rules.py``, the public ``UpdateRule`` hook), chosen
with ``CostmapEngine(settings, intrinsics, "drm_rgf", rule="rate")`` or ``settings.rgf.rule``; the
paper's Eq. 3 stays the default. ``VariantEngine`` is that call under its old name.
"""

from __future__ import annotations

from glareguard.camera import Intrinsics
from glareguard.errors import InputError
from services.fusion.engine import Backend, CostmapEngine
from services.fusion.rules import PAPER, UPDATE_RULES
from services.fusion.settings import FusionSettings

# Every named rule besides the paper's.
VARIANTS: tuple[str, ...] = tuple(name for name in UPDATE_RULES if name != PAPER.name)


class VariantEngine(CostmapEngine):
    """``CostmapEngine(settings, intrinsics, "drm_rgf", backend, rule=variant)`` for a name in ``VARIANTS``."""

    def __init__(
        self,
        settings: FusionSettings,
        intrinsics: Intrinsics,
        variant: str = "rate",
        backend: Backend = "numba",
    ) -> None:
        if variant not in VARIANTS:
            raise InputError(f"unknown RGF variant {variant!r}; choose one of {', '.join(VARIANTS)}")
        super().__init__(settings, intrinsics, "drm_rgf", backend, rule=variant)
        self.variant = variant
