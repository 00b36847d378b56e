"""The reliability bench's per-frame cases run both shipped models on the service's path."""

from __future__ import annotations

from glareguard.bench.reliability import frame_benchmark


def test_frame_cases_cover_both_models_both_paths_and_threads() -> None:
    cases = frame_benchmark(runs=3, warmup=1)
    got = {(c["model"], c["path"], c["threads"]) for c in cases}
    assert got == {
        (m, p, t)
        for t in (1, 2)
        for m, p in (("drm_net", "numpy"), ("drm_net", "wire"), ("drm_net_fast", "wire"))
    }
    for c in cases:
        assert c["runs"] == 3 and c["frame_hw"] == [480, 848]
        assert 0.0 < c["min_ms"] <= c["median_ms"] and c["cpu_ms_per_frame"] > 0.0
    assert {tuple(c["input_hw"]) for c in cases if c["model"] == "drm_net_fast"} == {(128, 224)}
