"""A method is a depth filter followed by an integrator (the method table, no string dispatch); each
part owns its state and clears it on reset."""

from __future__ import annotations

import numpy as np
import pytest

from glareguard.services.fusion.engine import METHOD_TABLE, METHODS, CostmapEngine
from glareguard.services.fusion.filters import PassThrough, SpatialMedian, TemporalRejection
from glareguard.services.fusion.integrators import RgfIntegrator, TsdfIntegrator

from .helpers import TINY, level_pose, small_settings

PARTS = {
    "drm_rgf": (PassThrough, RgfIntegrator),
    "validity_gating": (PassThrough, RgfIntegrator),
    "spatial_median": (SpatialMedian, RgfIntegrator),
    "temporal_rejection": (TemporalRejection, RgfIntegrator),
    "baseline_tsdf": (PassThrough, TsdfIntegrator),
}


@pytest.mark.parametrize("method", METHODS)
def test_each_method_is_its_filter_and_integrator(method: str) -> None:
    eng = CostmapEngine(small_settings(), TINY, method)
    filt, integ = PARTS[method]
    assert type(eng.filter) is filt and type(eng.integrator) is integ
    assert METHOD_TABLE[method].uses_reliability == (method == "drm_rgf")
    if isinstance(eng.integrator, RgfIntegrator):
        # the baselines run the kernel with R = 1 in the weighted-and-gated mode and the paper's rule
        want = eng.settings.rgf.mode if method == "drm_rgf" else "weighted_gate"
        assert eng.integrator.mode == want


def test_reset_clears_the_filter_state_and_the_map() -> None:
    eng = CostmapEngine(small_settings(), TINY, "temporal_rejection")
    depth = np.full(TINY.shape, 1.5, np.float32)
    for _ in range(4):
        eng.update(depth, level_pose(0, 0, 0.3))
    assert isinstance(eng.filter, TemporalRejection)
    assert np.any(eng.filter.filter.last > 0) and np.any(eng.grid.layers["state"] != -1)
    eng.reset()
    assert not np.any(eng.filter.filter.last > 0)
    assert np.all(eng.grid.layers["state"] == -1) and np.all(eng.grid.layers["p"] == 0.5)
    assert eng.frame_index == 0
