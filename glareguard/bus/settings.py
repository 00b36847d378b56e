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
    shm_pool_bytes: int = Field(
        default=32 * 1024 * 1024,
        ge=0,
        description="Zenoh shared-memory pool for this session's large publications (0: none). Payloads "
        "of at least shm_min_bytes are written into it once, and subscribers on this host map them "
        "instead of reading them off a loopback socket (docs/design.md section 5); subscribers elsewhere, "
        "or sessions with transport/shared_memory/enabled false, get them over the network as before",
    )
    shm_min_bytes: int = Field(default=64 * 1024, ge=1, description="smallest payload sent through the pool")
    overrides: dict[str, Any] = Field(
        default_factory=dict,
        description="zenoh config paths -> JSON values, e.g. {'transport/shared_memory/enabled': true}",
    )
