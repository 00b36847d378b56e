"""`glareguard bench pipeline` machinery on a short run (the real figures come from the 60 s default)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from rich.console import Console

from glareguard.bench.pipeline import run_pipeline_bench


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_short_bench_report_is_consistent(tmp_path: Path, model_path: Path) -> None:
    model = model_path
    out = tmp_path / "bench.json"
    with open(os.devnull, "w") as sink:
        report = run_pipeline_bench(
            out,
            rate_hz=10.0,
            duration_s=3.0,
            ramp_rates=[15.0],
            ramp_duration_s=2.0,
            warmup_s=1.0,
            router=None,
            console=Console(file=sink),
            overrides={"reliability": [f"model_path={model}"]},
            prerender_frames=6,
        )
    assert json.loads(out.read_text()) == report
    main = report["main"]
    assert main["frames_published"] == main["costmaps_received"] + main["dropped"]
    assert 20 <= main["frames_published"] <= 40  # ~3 s at 10 Hz
    assert main["end_to_end_ms"]["count"] >= main["costmaps_received"]
    assert 0 < main["end_to_end_ms"]["p50"] <= main["end_to_end_ms"]["p99"] <= main["end_to_end_ms"]["max"]
    assert set(main["cpu_share"]) == {"monitor", "fusion", "reliability", "source", "bench+router"}
    assert main["cpu_share"]["reliability"] > 0
    assert {"reliability.infer", "fusion.update"} <= set(main["stages_ms"])
    assert report["ramp"] and report["ramp"][0]["rate_hz"] == 15.0
    assert report["highest_costmap_rate_hz"] > 0


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_short_overload_bench_scores_each_option(tmp_path: Path, model_path: Path) -> None:
    from glareguard.bench.overload import OPTIONS, run_overload_bench

    out = tmp_path / "overload.json"
    with open(os.devnull, "w") as sink:
        report = run_overload_bench(
            out,
            ["drop", "fuse"],
            busy=0,
            rate_hz=10.0,
            duration_s=4.0,
            warmup_s=1.0,
            scene="corridor",
            glare="L2",
            prerender=4,
            score_every=5,
            console=Console(file=sink),
        )
    assert json.loads(out.read_text()) == report
    drop, fuse = report["options"]
    assert (drop["option"], fuse["option"]) == ("drop", "fuse") and drop["overrides"] == OPTIONS["drop"]
    for r in (drop, fuse):
        assert r["costmaps"] > 0 and r["scored_costmaps"] >= 1
        assert 0.0 <= r["false_obstacle_rate"] <= 1.0 and 0.0 <= r["obstacle_recall"] <= 1.0
        assert r["of_them_health_degraded"] <= r["seconds_under_gated_limit"]
    # drop never publishes an ungated costmap outside the fallback (none in a run this short)
    assert drop["ungated_costmaps"] == 0 and drop["gated_share"] == 1.0
    c = drop["fusion_counters"]
    assert c["costmaps_out"] + c["frames_not_fused"] <= c["frames_in"]
