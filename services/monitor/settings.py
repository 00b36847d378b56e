"""Monitor service settings."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from glareguard.bus.settings import BusSettings
from schemas.messages import ROBOT_ID_PATTERN


class MonitorSettings(BaseModel):
    model_config = ConfigDict(extra="forbid")

    robot_id: str = Field(default="robot", pattern=ROBOT_ID_PATTERN)
    bus: BusSettings = Field(default_factory=BusSettings)
    host: str = Field(
        default="127.0.0.1", description="HTTP bind address; loopback unless deliberately exposed"
    )
    port: int = Field(default=8080, ge=0, le=65535)
    expected_services: list[str] = Field(default_factory=lambda: ["source", "reliability", "fusion"])
    heartbeat_stale_s: float = Field(default=2.0, gt=0, description="a heartbeat older than this is stale")
    costmap_stale_s: float = Field(default=2.0, gt=0, description="no costmap for this long: unhealthy")
    latency_window_s: float = Field(default=10.0, gt=0, description="sliding window of /latency")
    latency_max_samples: int = Field(default=2000, gt=0)
    transitions_kept: int = Field(default=50, gt=0, description="slow-down transitions listed by /slowdown")
    sse_interval_s: float = Field(default=0.5, gt=0)
    preview_interval_s: float = Field(
        default=0.5, gt=0, description="how often to decode a reliability preview"
    )
    heartbeat_period_s: float = Field(default=0.5, gt=0)
