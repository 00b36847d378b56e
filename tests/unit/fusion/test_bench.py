from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from glareguard.bench.fusion import BenchFrame, oracle_reliability, summarize, time_engine, world_points

from .helpers import TINY, level_pose


def test_oracle_reliability_hand_values() -> None:
    d = np.array([[2.0, 2.0, 0.0, 1.0]], np.float32)
    g = np.array([[2.0, 2.03, 2.0, 0.0]], np.float32)
    r = oracle_reliability(d, g)
    # sigma(2.03) = 0.01 + 0.005 * 2.03^2 = 0.0306045; exp(-0.03 / 0.0306045) = 0.37525...
    sigma = 0.01 + 0.005 * float(np.float32(2.03)) ** 2
    want = math.exp(-abs(2.0 - float(np.float32(2.03))) / sigma)
    assert r[0, 0] == 1.0
    assert r[0, 1] == pytest.approx(want, rel=1e-6)
    assert r[0, 2] == 0.0 and r[0, 3] == 0.0


def test_summarize() -> None:
    s = summarize([0.001, 0.002, 0.003])
    assert s["median_ms"] == pytest.approx(2.0)
    assert s["frames"] == 3
    assert s["p99_ms"] == pytest.approx(2.98)


def test_world_points_of_a_known_pixel() -> None:
    depth = np.zeros(TINY.shape, np.float32)
    depth[6, 8] = 2.0
    f = BenchFrame(
        np.zeros((*TINY.shape, 3), np.uint8), depth, np.ones(TINY.shape, np.float32), level_pose(1, 2, 0.5)
    )
    pts = world_points(f, TINY, stride=2, max_range_m=5.0)
    np.testing.assert_allclose(pts, [[3.0, 2.0, 0.5]], atol=1e-12)


def test_time_engine_runs_every_frame() -> None:
    rng = np.random.default_rng(0)
    frames = [
        BenchFrame(
            np.zeros((*TINY.shape, 3), np.uint8),
            rng.uniform(0.2, 6.0, TINY.shape).astype(np.float32),
            rng.random(TINY.shape).astype(np.float32),
            level_pose(0.1 * i, 0.0, 0.3),
        )
        for i in range(3)
    ]
    times, eng = time_engine(frames, TINY, "numba")
    assert len(times) == 3 and all(t > 0 for t in times)
    assert eng.frame_index == 3


@pytest.mark.slow
def test_bench_cli_writes_json(tmp_path: Path) -> None:
    out = tmp_path / "bench.json"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "glareguard",
            "bench",
            "fusion",
            "--out",
            str(out),
            "--frames",
            "2",
            "--octomap-frames",
            "1",
        ],
        capture_output=True,
        text=True,
        timeout=240,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    assert data["frames"] == 2
    res = data["results"]
    assert set(res) >= {"rgf", "rgf_numpy", "open3d_tsdf", "octomap"}
    assert res["rgf"]["median_ms"] > 0 and res["rgf_numpy"]["p99_ms"] > 0
    for peer in ("open3d_tsdf", "octomap"):
        assert "median_ms" in res[peer] or "skipped" in res[peer]
    assert data["identical_maps_numba_numpy"] is True
    assert "rgf vs open3d" in proc.stdout


def test_stride_bench_compares_every_stride_with_stride_1() -> None:
    from glareguard.bench.fusion import run_stride_bench

    res = run_stride_bench(n_frames=3, strides=(1, 2))
    one, two = res["strides"]["1"], res["strides"]["2"]
    assert one["cells_state_differs"] == one["occupied_lost"] == one["occupied_added"] == 0
    assert one["mean_abs_p_diff_seen"] == 0.0 and one["speedup_vs_stride_1"] == 1.0
    assert one["cells_seen"] > 0 and two["frames"] == 3
    assert two["occupied"] == one["occupied"] - two["occupied_lost"] + two["occupied_added"]


@pytest.mark.parametrize("strides", [(), (2, 1)])
def test_stride_bench_needs_stride_1_first(strides: tuple[int, ...]) -> None:
    from glareguard.bench.fusion import run_stride_bench
    from glareguard.errors import InputError

    with pytest.raises(InputError, match="start with 1"):
        run_stride_bench(n_frames=2, strides=strides)


def test_covering_frame_is_the_last_computed_one() -> None:
    from glareguard.bench.stride import covering_frame
    from glareguard.errors import InputError

    assert [covering_frame(t, 3) for t in range(7)] == [0, 0, 0, 3, 3, 3, 6]
    assert [covering_frame(t, 1) for t in range(3)] == [0, 1, 2]
    for t, s in ((-1, 2), (0, 0)):
        with pytest.raises(InputError):
            covering_frame(t, s)


def test_reliability_stride_bench_pairs_every_stride_with_stride_1_on_the_same_frames() -> None:
    from glareguard.bench.stride import run_stride_accuracy_bench

    res = run_stride_accuracy_bench(strides=(1, 2), scenes=("corridor",), seeds=(0,), n_frames=4)
    one, two = res["strides"]["1"], res["strides"]["2"]
    assert one["auprc"] == one["auprc_stride_1_same_frames"] and one["occupied_lost"] == 0
    assert one["drm_share_of_frames"] == 1.0 and two["drm_share_of_frames"] == 0.5
    # frame 1 and 3 reuse the map of the frame before: 33 ms, well inside the reuse bounds
    assert two["frames_not_fused"] == 0 and two["auprc_stride_1_same_frames"] == one["auprc"]
    assert 0.0 < two["auprc"] <= 1.0 and res["sequences"][0]["frames"] == 4


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"strides": (2, 1)}, "start with 1"),
        ({"scenes": ("moon",)}, "unknown scene"),
        ({"n_frames": 1}, "n_frames"),
    ],
)
def test_reliability_stride_bench_refuses_bad_input_before_rendering(
    kw: dict[str, object], match: str
) -> None:
    from glareguard.bench.stride import run_stride_accuracy_bench
    from glareguard.errors import InputError

    with pytest.raises(InputError, match=match):
        run_stride_accuracy_bench(**kw)  # type: ignore[arg-type]
