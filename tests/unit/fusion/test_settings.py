from __future__ import annotations

import pytest

from glareguard.errors import ConfigError
from glareguard.services.fusion.settings import FusionSettings
from glareguard.settings import load_settings


def test_defaults_are_table_ii() -> None:
    s = FusionSettings()
    assert (s.sensor.range_min_m, s.sensor.range_max_m) == (0.17, 10.0)
    assert (s.grid.size_m, s.grid.resolution_m, s.grid.cells) == (12.0, 0.05, 240)
    assert (s.band.z_min_m, s.band.z_max_m) == (0.1, 2.0)
    assert (s.ranges.mark_range_m, s.ranges.clear_range_m) == (5.0, 5.0)
    assert (s.hysteresis.t_on, s.hysteresis.t_off) == (0.7, 0.5)
    assert (s.rgf.mode, s.rgf.lambda_, s.rgf.tau_r) == ("weighted_gate", 0.85, 0.3)
    assert s.inflation.inflation_radius_m == 0.55
    assert (s.inflation.cost_scaling_factor, s.inflation.inscribed_radius_m) == (10.0, 0.11)
    b = s.baselines
    assert (b.median_kernel, b.temporal_alpha, b.temporal_delta) == (5, 0.4, 20.0)
    assert (b.temporal_persistence_valid, b.temporal_persistence_window) == (2, 4)
    assert (b.tsdf_voxel_m, b.tsdf_truncation_m, b.tsdf_max_weight) == (0.05, 0.15, 5.0)


def test_overrides_accept_lambda_alias() -> None:
    s = load_settings(FusionSettings, None, ["rgf.lambda=0.9", "rgf.mode=gate_only"])
    assert s.rgf.lambda_ == 0.9
    assert s.rgf.mode == "gate_only"


@pytest.mark.parametrize(
    "override",
    [
        "hysteresis.t_off=0.8",
        "band.z_min_m=3.0",
        "sensor.range_min_m=11",
        "rgf.mode=fancy",
        "rgf.tau_r=1.5",
        "baselines.median_kernel=4",
        "degraded.off_ratio=0.9",
        "grid.nonsense=1",
    ],
)
def test_invalid_settings_raise_config_error(override: str) -> None:
    with pytest.raises(ConfigError):
        load_settings(FusionSettings, None, [override])
