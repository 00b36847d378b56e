"""Settings of the reliability service: bus + robot + model."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

from glareguard.bus.settings import BusSettings
from glareguard.schemas.codec import DEFAULT_MAX_BYTES
from glareguard.schemas.messages import MAX_COVERS_FRAMES, ROBOT_ID_PATTERN


class ReliabilityServiceSettings(BaseModel):
    model_config = ConfigDict(extra="forbid", protected_namespaces=())

    robot_id: str = Field(default="robot", pattern=ROBOT_ID_PATTERN)
    bus: BusSettings = Field(default_factory=BusSettings)
    model_path: Path | None = Field(default=None, description="ONNX model of your own; default: `model`")
    model: Literal["drm_net", "drm_net_fast"] = Field(
        default="drm_net",
        description="shipped model when model_path is null: drm_net (the paper's 320x240 input) or "
        "drm_net_fast (same weights at 224x128, about a third of the inference; docs/model.md)",
    )

    def resolved_model_path(self) -> Path:
        """``model_path``, or the shipped ``model``'s file."""
        from glareguard.services.reliability.model_file import shipped_model_path

        return self.model_path if self.model_path is not None else shipped_model_path(self.model)

    threads: int = Field(
        default=1,
        ge=0,
        le=64,
        description="ONNX Runtime intra-op threads; 0: one per CPU core this process may run on, at most "
        "4. One by default: a second thread cut DRM-Net's wall time by a few percent at about 60 % more "
        "CPU per frame on a 2-core host (glareguard bench reliability, frame_cases), CPU that fusion "
        "and the other cameras need",
    )

    def inference_threads(self) -> int:
        """``threads``, with 0 resolved against the cores this process may use."""
        if self.threads:
            return self.threads
        import os

        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
        return max(1, min(4, cores))

    providers: list[str] | None = Field(
        default=None, description="ONNX Runtime providers; default: best available"
    )
    bits: Literal[8, 16] = Field(default=8, description="quantisation of published maps")
    use_temporal: bool = Field(default=True, description="feed |D_t - D_t-1| from the previous served frame")
    frame_buffer: int = Field(
        default=1,
        ge=1,
        le=64,
        description="frames held while one is inferred: 1 = always serve the newest (live); a replay in "
        "lossless flow sets its flow window, so no frame is overwritten",
    )
    frame_stride: Annotated[int, Field(ge=1, le=MAX_COVERS_FRAMES)] | Literal["auto"] = Field(
        default=1,
        description="compute a map for one frame in every frame_stride of each camera; each map says it "
        "covers the frames up to the next one (covers_frames), and fusion gates those with it within its "
        "reuse bounds (docs/services.md). 1: a map per frame. auto: the smallest stride up to "
        "max_frame_stride whose load (frames per second x measured map time / stride) fits "
        "stride_budget_cores, so a loaded host announces covered frames instead of falling behind. What 2 "
        "and 3 cost in accuracy: glareguard bench reliability-stride (docs/bench/reliability-stride.json)",
    )
    max_frame_stride: int = Field(default=3, ge=1, le=MAX_COVERS_FRAMES, description="the most auto may pick")
    stride_budget_cores: float = Field(
        default=0.6, gt=0, le=64, description="cores auto lets the reliability maps take"
    )
    warmup: bool = Field(default=True, description="run the model on a blank frame before the first one")
    heartbeat_period_s: float = Field(default=0.5, gt=0)
    max_message_bytes: int = Field(default=DEFAULT_MAX_BYTES, gt=0)
