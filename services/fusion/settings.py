"""Settings of the fusion core: every Table II value and every docs/design.md section 3 default is a field.

Nested sections keep overrides readable (``rgf.tau_r=0.4``, ``grid.size_m=8``). Defaults are the paper's
Table II unless the docstring of a field says where else they come from.
"""

from __future__ import annotations

from typing import Literal

from pydantic import AliasChoices, BaseModel, ConfigDict, Field, model_validator

RgfMode = Literal["weighted_gate", "weighted_only", "gate_only"]
RgfRule = Literal["paper", "rate"]  # the names of services.fusion.rules.UPDATE_RULES
DegradedDenominator = Literal["valid", "all"]
DegradedTrigger = Literal["image", "path"]  # services.fusion.degraded
# The engine's methods (engine.METHOD_TABLE composes each from a filter and an integrator) and backends.
Method = Literal["drm_rgf", "validity_gating", "spatial_median", "temporal_rejection", "baseline_tsdf"]
Backend = Literal["numba", "numpy"]


class _Section(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", populate_by_name=True)


class SensorSettings(_Section):
    """Depth validity gate: depth outside [range_min_m, range_max_m] counts as no measurement."""

    range_min_m: float = Field(0.17, gt=0.0)
    range_max_m: float = Field(10.0, gt=0.0)

    @model_validator(mode="after")
    def _ordered(self) -> SensorSettings:
        if self.range_min_m >= self.range_max_m:
            raise ValueError("sensor.range_min_m must be below sensor.range_max_m")
        return self


class GridSettings(_Section):
    """The rolling 2-D window centred on the robot (12 x 12 m at 0.05 m in Table II)."""

    size_m: float = Field(12.0, gt=0.0)
    resolution_m: float = Field(0.05, gt=0.0)

    @property
    def cells(self) -> int:
        """Cells per side (rows == cols)."""
        return max(1, round(self.size_m / self.resolution_m))


class BandSettings(_Section):
    """2.5-D projection height band in world z; endpoints below it are floor hits (free evidence).

    ``mirror_below_m`` (not the paper's; None, the default, keeps its rule): an endpoint more than this
    far below the floor (world z < -mirror_below_m, the floor at z = 0) cannot be a surface, it is the
    mirror image a glossy floor shows. With a value such an endpoint is moved back along its ray to
    where the ray meets the floor and is a floor hit there, and its ray ends there: it no longer clears
    the cell under the mirror image, which is often a real obstacle's (docs/fusion.md).

    ``floor_clears`` True (docs/design.md section 3): an accepted endpoint below the band is a floor hit
    and casts a free-space ray. False (an experiment, not the paper's; the RGF integrator of every
    method, TSDF unaffected): such endpoints are dropped before marking and clearing, as Nav2's obstacle
    layer drops points under ``min_obstacle_height``, so only rays to endpoints in the band clear.
    """

    z_min_m: float = 0.1
    z_max_m: float = 2.0
    mirror_below_m: float | None = Field(None, gt=0.0)
    floor_clears: bool = True

    @model_validator(mode="after")
    def _ordered(self) -> BandSettings:
        if self.z_min_m >= self.z_max_m:
            raise ValueError("band.z_min_m must be below band.z_max_m")
        return self


class RangeSettings(_Section):
    """Mark/clear range (5 m in Table II), measured from the camera's optical centre."""

    mark_range_m: float = Field(5.0, gt=0.0)
    clear_range_m: float = Field(5.0, gt=0.0)


class RgfSettings(_Section):
    """Eq. 3-4: ``mode`` picks the Table VI variant; ``lambda_`` is the forgetting factor.

    ``rule`` is the per-cell update rule (``services/fusion/rules.py``): ``paper`` (Eq. 3) or the named
    variant ``rate`` (needs ``mode`` weighted_gate; the engine checks).

    ``pixel_stride`` s > 1 fuses every s-th pixel of every s-th row (the RGF integrator only, so the
    RGF baselines too; TSDF projects voxels and is unaffected): about s^2 less kernel work. Keep the
    pixel pitch at the clear range below a cell (docs/fusion.md).
    """

    mode: RgfMode = "weighted_gate"
    rule: RgfRule = "paper"
    lambda_: float = Field(0.85, ge=0.0, lt=1.0, validation_alias=AliasChoices("lambda_", "lambda"))
    tau_r: float = Field(0.3, ge=0.0, le=1.0)
    pixel_stride: int = Field(1, ge=1, le=8)


class PaneSettings(_Section):
    """Pane completion (``services/fusion/panes.py``, drm_rgf only): unreliable runs between two reliable
    obstacle edges that look like a surface there become that surface. Off by default (not the paper's).

    ``max_run_fraction`` is of the image width; the shares are of the run's pixels; ``plane_tolerance``
    is relative to the plane's depth.
    """

    enabled: bool = False
    min_run_px: int = Field(3, ge=1)
    max_run_fraction: float = Field(0.6, gt=0.0, le=1.0)
    max_span_m: float = Field(2.0, gt=0.0)
    plane_tolerance: float = Field(0.05, ge=0.0, lt=1.0)
    min_support: float = Field(0.3, ge=0.0, le=1.0)
    max_in_front: float = Field(0.1, ge=0.0, le=1.0)


class HysteresisSettings(_Section):
    """Binarisation thresholds: occupied when p >= t_on, leaves occupied only when p < t_off."""

    t_on: float = Field(0.7, gt=0.0, le=1.0)
    t_off: float = Field(0.5, ge=0.0, lt=1.0)

    @model_validator(mode="after")
    def _ordered(self) -> HysteresisSettings:
        if self.t_off > self.t_on:
            raise ValueError("hysteresis.t_off must not exceed hysteresis.t_on")
        return self


class InflationSettings(_Section):
    """Nav2 InflationLayer: inflation radius 0.55 m (Table II), k = 10 and robot radius 0.1 + 0.01 (Nav2)."""

    inflation_radius_m: float = Field(0.55, ge=0.0)
    cost_scaling_factor: float = Field(10.0, ge=0.0)
    inscribed_radius_m: float = Field(0.11, ge=0.0)
    inflate_unknown: bool = False


class DegradedSettings(_Section):
    """Degraded sensing mode (Discussion C): a per-frame ratio, EMA-smoothed, with on/off thresholds.

    ``trigger`` picks the ratio (``services/fusion/degraded.py``): ``path`` (default), the share of the
    path cells ahead (``path_length_m`` x 2 ``path_half_width_m``) whose obstacle evidence this frame
    came only from pixels with R < tau_R, or ``image``, the share of low-R pixels in the frame
    (``denominator``). ``on_ratio`` / ``off_ratio`` are in the chosen trigger's ratio. The defaults
    are the path trigger as measured in closed loop (docs/degraded-mode.md); the original image rule
    of Discussion C is ``trigger=image on_ratio=0.5 off_ratio=0.35 release_frames=0``.
    ``release_frames``: frames the smoothed ratio must stay below ``off_ratio`` before the mode turns
    off (60 = 2 s at 30 FPS).
    """

    trigger: DegradedTrigger = "path"
    alpha: float = Field(0.2, gt=0.0, le=1.0)
    # calibrated for the shipped DRM-Net (docs/degraded-mode.md): a retrained model changes the
    # ratio's distribution, and the previous model's 0.1 / 0.07 never fired with this one
    on_ratio: float = Field(0.05, ge=0.0, le=1.0)
    off_ratio: float = Field(0.035, ge=0.0, le=1.0)
    denominator: DegradedDenominator = "valid"
    release_frames: int = Field(60, ge=0)
    path_length_m: float = Field(1.2, gt=0.0, le=10.0)
    path_half_width_m: float = Field(0.3, gt=0.0, le=5.0)
    # The frame is subsampled to at most this many columns (same stride for rows) for the path
    # trigger, so its counts mean the same at 848 x 480 as at the 424 x 240 it was calibrated on.
    path_max_width_px: int = Field(424, ge=1)

    @model_validator(mode="after")
    def _ordered(self) -> DegradedSettings:
        if self.off_ratio > self.on_ratio:
            raise ValueError("degraded.off_ratio must not exceed degraded.on_ratio")
        return self


class BaselineSettings(_Section):
    """Parameters of the four baselines (docs/design.md section 3)."""

    median_kernel: int = Field(5, ge=1)
    median_min_valid_fraction: float = Field(0.5, gt=0.0, le=1.0)
    temporal_alpha: float = Field(0.4, gt=0.0, le=1.0)
    temporal_delta: float = Field(20.0, gt=0.0)  # in depth units (1/depth_scale m): 20 mm at scale 1000
    temporal_persistence_valid: int = Field(2, ge=1, le=8)
    temporal_persistence_window: int = Field(4, ge=1, le=8)
    tsdf_voxel_m: float = Field(0.05, gt=0.0)
    tsdf_truncation_m: float = Field(0.15, gt=0.0)
    tsdf_max_weight: float = Field(5.0, gt=0.0)

    @model_validator(mode="after")
    def _checks(self) -> BaselineSettings:
        if self.median_kernel % 2 != 1:
            raise ValueError("baselines.median_kernel must be odd")
        if self.temporal_persistence_valid > self.temporal_persistence_window:
            raise ValueError("baselines.temporal_persistence_valid must not exceed the window")
        return self


class FusionSettings(_Section):
    """All settings of the fusion core; ``FusionSettings()`` is the paper's configuration."""

    sensor: SensorSettings = SensorSettings()
    grid: GridSettings = GridSettings()
    band: BandSettings = BandSettings()
    ranges: RangeSettings = RangeSettings()
    rgf: RgfSettings = RgfSettings()
    panes: PaneSettings = PaneSettings()
    hysteresis: HysteresisSettings = HysteresisSettings()
    inflation: InflationSettings = InflationSettings()
    degraded: DegradedSettings = DegradedSettings()
    baselines: BaselineSettings = BaselineSettings()
