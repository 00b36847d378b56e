"""Settings of the fusion service: bus + robot + the fusion core's settings + pairing/fallback timing."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from glareguard.bus.settings import BusSettings
from glareguard.schemas.codec import DEFAULT_MAX_BYTES
from glareguard.schemas.messages import ROBOT_ID_PATTERN
from glareguard.services.fusion.settings import Backend, FusionSettings, Method


class FusionServiceSettings(BaseModel):
    model_config = ConfigDict(extra="forbid")

    robot_id: str = Field(default="robot", pattern=ROBOT_ID_PATTERN)
    bus: BusSettings = Field(default_factory=BusSettings)
    fusion: FusionSettings = Field(default_factory=FusionSettings)
    method: Method = Field(default="drm_rgf", description="primary method (drm_rgf needs reliability maps)")
    backend: Backend = Field(default="numba", description="numba (fast) or numpy (reference)")
    join_wait_s: float = Field(
        default=0.3,
        gt=0,
        description="the longest a frame waits for its reliability map before it is fused without one",
    )
    join_wait_periods: float = Field(
        default=2.0,
        gt=0,
        description="a frame waits at most this many source frame periods (estimated from capture "
        "stamps) for its map, capped by join_wait_s",
    )
    join_wait_min_s: float = Field(
        default=0.05,
        gt=0,
        description="but at least this long (the reliability stage's own latency), whatever the rate",
    )
    overload: Literal["drop", "reuse", "fuse"] = Field(
        default="reuse",
        description="a frame whose reliability map never comes (the reliability service skipped it or "
        "it is late): reuse the newest map within the reuse_* bounds, else drop the frame (reuse); "
        "drop it (drop); or fuse it ungated with validity gating (fuse, counted and flagged)",
    )
    reuse_max_age_s: float = Field(
        default=0.1, ge=0, description="reuse a map for frames captured at most this long from its frame"
    )
    reuse_max_translation_m: float = Field(
        default=0.05, ge=0, description="... while the camera moved at most this far"
    )
    reuse_max_rotation_deg: float = Field(default=3.0, ge=0, description="... and turned at most this much")
    pairing: Literal["live", "lossless"] = Field(
        default="live",
        description="live: a frame waits join_wait_* for its map; lossless (replays): it waits until the "
        "map comes or reliability_timeout_s passes without any map",
    )
    gate_window_s: float = Field(
        default=1.0, gt=0, description="window of the ungated-share rule of the slow-down"
    )
    max_ungated_share: float = Field(
        default=0.02,
        ge=0,
        lt=1,
        description="slow down (reason ungated_frames) when more of the window's costmaps were ungated",
    )
    warmup: bool = Field(default=True, description="compile the fusion kernels before the first frame")
    join_wait_latency_factor: float = Field(
        default=1.5,
        ge=0,
        description="a frame also waits this many times the longest recent wait of a frame that got "
        "its map (the reliability stage's latency, which grows under CPU load); 0 turns it off",
    )
    reliability_timeout_s: float = Field(
        default=1.0, gt=0, description="no reliability map for this long: fall back to validity gating"
    )
    max_pending: int = Field(
        default=16,
        ge=1,
        description="frames/maps buffered and held while pairing (a stall longer than this many frames "
        "loses frames: frames_overwritten)",
    )
    slowdown_period_s: float = Field(
        default=1.0, gt=0, description="re-publish the slow-down state this often"
    )
    heartbeat_period_s: float = Field(default=0.5, gt=0)
    max_message_bytes: int = Field(default=DEFAULT_MAX_BYTES, gt=0)
