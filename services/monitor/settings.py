"""Monitor service settings."""

from __future__ import annotations

import re
from typing import Self

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from glareguard.bus.settings import BusSettings
from glareguard.schemas.messages import ROBOT_ID_PATTERN


class MonitorSettings(BaseModel):
    model_config = ConfigDict(extra="forbid")

    robot_id: str = Field(
        default="robot",
        pattern=ROBOT_ID_PATTERN,
        description="the default robot: the one the endpoints show without ?robot=; robot_ids[0] when given",
    )
    robot_ids: list[str] = Field(
        default_factory=list,
        description="every robot this monitor watches (empty: just robot_id); the first is the default",
    )
    bus: BusSettings = Field(default_factory=BusSettings)
    host: str = Field(
        default="127.0.0.1", description="HTTP bind address; loopback unless deliberately exposed"
    )
    port: int = Field(default=8080, ge=0, le=65535)
    expected_services: list[str] = Field(default_factory=lambda: ["source", "reliability", "fusion"])
    heartbeat_stale_s: float = Field(default=2.0, gt=0, description="a heartbeat older than this is stale")
    costmap_stale_s: float = Field(default=1.0, gt=0, description="no costmap for this long: unhealthy")
    gate_window_s: float = Field(
        default=1.0, gt=0, description="window over which the share of ungated costmaps is judged"
    )
    max_ungated_share: float = Field(
        default=0.02,
        ge=0.0,
        le=1.0,
        description="more than this share of the window's costmaps fused without the reliability gate "
        "(Costmap.gated false): degraded",
    )
    max_reused_share: float = Field(
        default=0.75,
        ge=0.0,
        le=1.0,
        description="more than this share of the window's costmaps gated by another frame's reliability "
        "map (fusion's overload rule reused it): degraded; 0.75 is fewer than 1 in 4 fused frames with "
        "a map of their own",
    )
    latency_window_s: float = Field(default=10.0, gt=0, description="sliding window of /latency")
    latency_max_samples: int = Field(default=2000, gt=0)
    transitions_kept: int = Field(default=50, gt=0, description="slow-down transitions listed by /slowdown")
    sse_interval_s: float = Field(default=0.5, gt=0)
    preview_interval_s: float = Field(
        default=0.5, gt=0, description="how often to decode a reliability preview"
    )
    rgb_overlay: bool = Field(
        default=False,
        description="also subscribe to the raw RGB-D frames (newest only) to draw the reliability preview "
        "over the camera image: on the robot's own host only (no ACL role grants frames to readers), and "
        "every frame then reaches the monitor process",
    )
    heartbeat_period_s: float = Field(default=0.5, gt=0)

    @field_validator("robot_id", "robot_ids", mode="before")
    @classmethod
    def _ids_as_text(cls, value: object) -> object:
        """Robot ids are names: ``--set robot_ids=[7,8]`` or an env file's ``[7,8]`` parse as numbers."""
        if isinstance(value, bool):
            return value
        if isinstance(value, int):
            return str(value)
        if isinstance(value, list):
            return [str(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in value]
        return value

    @model_validator(mode="after")
    def _robots(self) -> Self:
        """Fill ``robot_ids`` from ``robot_id`` (one robot) or make ``robot_id`` its first entry."""
        if not self.robot_ids:
            self.robot_ids = [self.robot_id]
            return self
        bad = [r for r in self.robot_ids if not re.match(ROBOT_ID_PATTERN, r)]
        if bad:
            raise ValueError(f"robot ids {bad} must match {ROBOT_ID_PATTERN}")
        if len(set(self.robot_ids)) != len(self.robot_ids):
            raise ValueError(f"robot_ids has duplicates: {self.robot_ids}")
        # A list wins over robot_id, so a settings file's robot_id never fights a --set robot_ids=[...].
        self.robot_id = self.robot_ids[0]
        return self
