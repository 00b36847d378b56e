"""Fleet-bench and soak report arithmetic on hand-made inputs."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from glareguard.deploy.fleet import CostmapFrames, summarise
from glareguard.deploy.soak import SoakOptions, _report


def robot(p50: float, p99: float, payload: float, link: float, missing: int) -> dict[str, Any]:
    return {
        "costmaps_per_s": 10.0,
        "payload_bytes_per_s": payload,
        "link_rx_bytes_per_s": link,
        "latency_ms": {"p50": p50, "p99": p99},
        "seq_missing": missing,
    }


def test_fleet_summary_means_maxima_and_ratio() -> None:
    results = [
        {
            "robots": 2,
            "encodings": {
                "full": {
                    "edge_cpu_core_share": 0.1,
                    "per_robot": {"a": robot(1.0, 5.0, 1e6, 1.2e6, 0), "b": robot(3.0, 9.0, 1e6, 0.8e6, 2)},
                },
                "zlib": {
                    "edge_cpu_core_share": 0.05,
                    "per_robot": {"a": robot(2.0, 4.0, 5e4, 5e4, 0), "b": robot(2.0, 6.0, 5e4, 5e4, 0)},
                },
            },
        }
    ]
    s = summarise(results)
    full, z = s["rows"]
    assert full["encoding"] == "full" and full["robots"] == 2
    assert full["latency_p50_ms"] == pytest.approx(2.0)  # mean over robots
    assert full["latency_p99_ms"] == pytest.approx(9.0)  # worst robot
    assert full["link_kB_per_s_per_robot"] == pytest.approx(1000.0)
    assert full["seq_missing"] == 2 and z["seq_missing"] == 0
    assert s["link_bytes_ratio_full_over_zlib"] == pytest.approx(1000.0 / 50.0)


def test_costmap_frames_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "f.npz"
    costs = np.arange(2 * 3 * 4, dtype=np.uint8).reshape(2, 3, 4)
    np.savez_compressed(path, costs=costs, origin=np.zeros((2, 2)), resolution_m=np.float64(0.05))
    frames = CostmapFrames.load(path)
    assert np.array_equal(frames.costs, costs) and frames.resolution_m == 0.05


def test_soak_report_growth_and_checks() -> None:
    mb = 2**20
    series: list[dict[str, Any]] = [
        {"t_s": 0.0, "rss": {"fusion": 100 * mb, "source": 200 * mb}},
        {"t_s": 300.0, "rss": {"fusion": 110 * mb, "source": 201 * mb}},
        {"t_s": 600.0, "rss": {"fusion": 103 * mb, "source": 202 * mb}},
    ]
    edge = {"seq": {"received": 18000, "missing": 0, "gap_events": 0}, "latency_ms": {"p99": 40.0}}
    rep = _report(SoakOptions(), series, edge, {}, {"status": "ok", "services": {}}, {})
    assert rep["rss"]["fusion"]["growth_pct"] == pytest.approx(3.0)
    assert rep["rss"]["fusion"]["max_mb"] == pytest.approx(110.0)
    assert rep["rss"]["source"]["growth_pct"] == pytest.approx(1.0)
    assert rep["checks"] == {
        "zero_seq_gaps_at_edge": True,
        "rss_growth_under_limit": True,
        "no_process_exited": True,
    }
    series[-1]["rss"]["fusion"] = 106 * mb
    assert rep["missing_between_hosts_estimate"] is None  # no robot-side watcher figures
    bad = _report(
        SoakOptions(), series, {"seq": {"missing": 3}}, {"seq": {"missing": 1}}, {}, {"reliability": -9}
    )
    assert bad["missing_between_hosts_estimate"] == 2  # 1 never published, 2 lost between the hosts
    assert bad["checks"] == {
        "zero_seq_gaps_at_edge": False,
        "rss_growth_under_limit": False,
        "no_process_exited": False,
    }


def test_soak_report_window_counters_and_load() -> None:
    series: list[dict[str, Any]] = [{"t_s": 0.0, "rss": {"fusion": 1}}, {"t_s": 1.0, "rss": {"fusion": 1}}]
    start = {
        "source": {"frames_out": 600},
        "fusion": {"costmaps_out": 590, "frames_without_reliability": 7, "frames_reliability_skipped": 5},
        "reliability": {"frames_skipped": 9},
    }
    end = {
        "services": {
            "source": {"counters": {"frames_out": 18600}},
            "fusion": {
                "counters": {
                    "costmaps_out": 18590,
                    "frames_without_reliability": 107,
                    "frames_reliability_skipped": 95,
                    "frames_reliability_late": 10,
                    "maps_late": 4,
                }
            },
            "reliability": {"counters": {"frames_skipped": 3}},  # restarted: counts from 0 again
        }
    }
    load = {"before_start": [1.0, 1.0, 1.0], "window_start": [2.0, 1.5, 1.1], "window_end": [2.2, 2.1, 1.9]}
    rep = _report(SoakOptions(), series, {"seq": {"missing": 0}}, {}, end, {}, start, load)
    w = rep["window"]
    assert (w["frames_published"], w["costmaps_fused"]) == (18000, 18000)
    assert w["frames_without_reliability"] == 100
    assert w["without_reliability_by_reason"] == {
        "frames_reliability_skipped": 90,
        "frames_reliability_late": 10,
    }
    assert w["maps_late"] == 4 and w["reliability_frames_skipped"] == 3
    assert rep["load_average"] == load
