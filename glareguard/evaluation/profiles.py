"""Evaluation profiles: how many trials per setting, at which sensor resolution, on how many workers.

``quick`` is for development and CI-sized checks (1-3 trials per setting at half resolution, finishes in
minutes on 2 cores); ``full`` is the paper's protocol (Table II: N >= 20 runs per setting) at 424 x 240 on both cores;
``full-native`` is the same at the D435's 848 x 480.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from glareguard.errors import ConfigError


class EvalProfile(BaseModel):
    """Sizes of one evaluation run; every table's trial count is a field."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str
    width: int = Field(848, gt=0)
    height: int = Field(480, gt=0)
    workers: int = Field(2, ge=1)
    trials_v: int = Field(21, ge=1)  # Table V: per (level, method); trials cycle over the three scenes
    trials_vi: int = Field(21, ge=1)  # Table VI / variants at L2
    trials_vii: int = Field(21, ge=1)  # Table VII at L2
    trials_viii: int = Field(20, ge=1)  # Table VIII: per scene and method at L2
    trials_iv: int = Field(21, ge=1)  # Table IV: per ablation model at L2
    trials_degraded: int = Field(20, ge=1)  # degraded-mode table: per scene variant, with / without
    min_distance_m: float = 4.0
    max_distance_m: float = 9.0
    runtime_frames: int = Field(200, ge=5)  # Table X frames per method
    # Cameras of the standard rig on the robot (1 = front only, the paper's setup; 3 = front + sides)
    cameras: int = Field(1, ge=1, le=4)


PROFILES: dict[str, EvalProfile] = {
    "quick": EvalProfile(
        name="quick",
        width=424,
        height=240,
        trials_v=3,
        trials_vi=2,
        trials_vii=2,
        trials_viii=1,
        trials_iv=3,
        trials_degraded=1,
        min_distance_m=3.0,
        max_distance_m=5.0,
        runtime_frames=20,
    ),
    # Half resolution: at 848 x 480 a closed-loop step ray-casts and fuses four times the pixels and the
    # full protocol would not fit the machine; DRM-Net sees 320 x 240 either way.
    "full": EvalProfile(name="full", width=424, height=240),
    "full-native": EvalProfile(name="full-native"),
    "tiny": EvalProfile(
        name="tiny",
        width=212,
        height=120,
        workers=1,
        trials_v=1,
        trials_vi=1,
        trials_vii=1,
        trials_viii=1,
        trials_iv=1,
        trials_degraded=1,
        min_distance_m=2.0,
        max_distance_m=3.0,
        runtime_frames=5,
    ),
}


def get_profile(name: str, **overrides: object) -> EvalProfile:
    """The named profile with field overrides (e.g. ``workers=1``); ConfigError for an unknown name."""
    if name not in PROFILES:
        raise ConfigError(f"unknown evaluation profile {name!r}; choose one of {', '.join(PROFILES)}")
    prof = PROFILES[name]
    return (
        prof.model_copy(update={k: v for k, v in overrides.items() if v is not None}) if overrides else prof
    )
