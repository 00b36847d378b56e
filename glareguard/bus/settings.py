"""Bus settings: how a service joins the Zenoh network."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

DEFAULT_ROUTER = "tcp/127.0.0.1:7447"


class BusSettings(BaseModel):
    """Zenoh session settings; ``config_file`` (a zenoh JSON5 config) is read first, the fields override it."""

    model_config = ConfigDict(extra="forbid")

    mode: Literal["peer", "client", "router"] = "peer"
    listen: list[str] = Field(
        default_factory=list, description="endpoints to listen on, e.g. tcp/127.0.0.1:7447"
    )
    connect: list[str] = Field(
        default_factory=lambda: [DEFAULT_ROUTER], description="endpoints to connect to"
    )
    multicast_scouting: bool = Field(default=False, description="off by default: explicit endpoints only")
    config_file: Path | None = None
    overrides: dict[str, Any] = Field(
        default_factory=dict,
        description="zenoh config paths -> JSON values, e.g. {'transport/shared_memory/enabled': true}",
    )
