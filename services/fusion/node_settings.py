"""Settings of the fusion service: bus + robot + the fusion core's settings + join/fallback timing."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from glareguard.bus.settings import BusSettings
from schemas.codec import DEFAULT_MAX_BYTES
from schemas.messages import ROBOT_ID_PATTERN
from services.fusion.settings import FusionSettings


class FusionServiceSettings(BaseModel):
    model_config = ConfigDict(extra="forbid")

    robot_id: str = Field(default="robot", pattern=ROBOT_ID_PATTERN)
    bus: BusSettings = Field(default_factory=BusSettings)
    fusion: FusionSettings = Field(default_factory=FusionSettings)
    method: str = Field(default="drm_rgf", description="primary method (drm_rgf needs reliability maps)")
    backend: str = Field(default="numba", description="numba (fast) or numpy (reference)")
    join_wait_s: float = Field(
        default=0.15, gt=0, description="how long a frame waits for its reliability map"
    )
    reliability_timeout_s: float = Field(
        default=1.0, gt=0, description="no reliability map for this long: fall back to validity gating"
    )
    max_pending: int = Field(default=8, ge=1, description="frames/maps held while joining")
    slowdown_period_s: float = Field(
        default=1.0, gt=0, description="re-publish the slow-down state this often"
    )
    heartbeat_period_s: float = Field(default=0.5, gt=0)
    max_message_bytes: int = Field(default=DEFAULT_MAX_BYTES, gt=0)
