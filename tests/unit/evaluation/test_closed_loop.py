"""One tiny closed-loop trial per kind of method through the real simulator and engine."""

import math

import pytest

from glareguard.evaluation.jobs import TrialSpec, run_spec


@pytest.mark.parametrize("method", ["baseline_tsdf", "validity_gating"])
def test_tiny_trial_record(method):
    spec = TrialSpec(
        "L0",
        method,
        "window",
        0,
        width=106,
        height=60,
        min_distance_m=2.0,
        max_distance_m=2.5,
        keep_maps=True,
    )
    r = run_spec(spec)
    assert r["key"] == spec.key
    assert r["outcome"] in ("success", "collision", "timeout")
    assert r["frames"] >= 1 and r["distance_m"] >= 0.0
    for k in ("FOR", "FSR"):
        assert 0.0 <= r[k] <= 1.0
    assert r["n_free_cells"] > 0
    assert not math.isnan(r["raw_evidence"]["hole_rate"])
    assert len(r["map_state"]) == len(r["map_reference"])


def test_open_loop_trial_maps_the_ideal_path():
    kw = dict(width=106, height=60, min_distance_m=2.0, max_distance_m=2.5, keep_maps=True)
    closed = run_spec(TrialSpec("L0", "validity_gating", "window", 0, **kw))
    opened = run_spec(TrialSpec("L0", "validity_gating", "window", 0, open_loop=True, **kw))
    assert opened["key"] != closed["key"] and opened["key"].endswith("open-loop")
    assert opened["open_loop"] and not closed["open_loop"]
    # The replay observes exactly the ideal robot's poses: one frame per pose of its trajectory.
    assert opened["trajectory"] == opened["ideal_trajectory"]
    assert opened["frames"] == len(opened["ideal_trajectory"])
    assert opened["outcome"] == "success" and 0.0 <= opened["FOR"] <= 1.0
