"""The per-sequence training cache (pure numpy)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from glareguard.errors import InputError, RecordingError
from glareguard.training.cache import build_cache, cache_is_current, open_cache

from .synthetic import make_sequence


def test_build_and_open_cache(tmp_path: Path) -> None:
    seq = make_sequence("s", frames=9)
    path = build_cache(seq, tmp_path, height=48, width=64)
    c = open_cache(path)
    assert len(c) == 9
    assert c.rgb.shape == (9, 48, 64, 3) and c.rgb.dtype == np.uint8
    assert c.depth.dtype == np.float32 and c.target.shape == (9, 48, 64)
    assert c.corrupt is not None and c.eval_mask is not None
    # holes are labelled 0 with weight 1
    holes = np.asarray(c.depth) == 0
    assert np.all(np.asarray(c.target)[holes] == 0) and np.all(np.asarray(c.weight)[holes] == 1)
    # most spike pixels (label) get a low target, most clean valid pixels a high one
    corrupt = np.asarray(c.corrupt) > 0
    spikes = corrupt & ~holes & (np.asarray(c.weight) > 0)
    clean = ~corrupt & (np.asarray(c.eval_mask) > 0) & (np.asarray(c.weight) > 0)
    assert np.mean(np.asarray(c.target)[spikes] < 0.5) > 0.8
    assert np.mean(np.asarray(c.target)[clean] > 0.5) > 0.9
    assert cache_is_current(path, "multiview", "soft")
    assert not cache_is_current(path, "temporal", "soft")


def test_temporal_and_binary_variants(tmp_path: Path) -> None:
    seq = make_sequence("t", frames=6)
    path = build_cache(seq, tmp_path, height=48, width=64, reference="temporal", target="binary")
    c = open_cache(path)
    assert set(np.unique(np.asarray(c.target))) <= {0.0, 1.0}
    assert c.meta["reference"] == "temporal"


def test_bad_sequences(tmp_path: Path) -> None:
    seq = make_sequence("u", frames=3)
    bad = type(seq)(seq.name, seq.intrinsics, seq.depth_m, seq.poses[:2], seq.rgb, None)
    with pytest.raises(InputError):
        build_cache(bad, tmp_path, height=48, width=64)
    with pytest.raises(RecordingError):
        open_cache(tmp_path / "missing")


def test_truth_reference_labels_every_wrong_valid_pixel(tmp_path: Path) -> None:
    # clean depth as D*: every spike pixel is labelled (the multi-view vote may leave some unlabelled)
    seq = make_sequence("g", frames=6)
    c = open_cache(build_cache(seq, tmp_path, height=48, width=64, reference="truth"))
    assert c.meta["reference"] == "truth" and cache_is_current(tmp_path / "g", "truth", "soft")
    corrupt = np.asarray(c.corrupt) > 0
    spikes = corrupt & (np.asarray(c.depth) > 0)
    assert spikes.sum() > 0
    assert np.all(np.asarray(c.weight)[spikes] == 1)
    assert np.mean(np.asarray(c.target)[spikes] < 0.5) > 0.99


def test_truth_reference_needs_clean_depth(tmp_path: Path) -> None:
    seq = make_sequence("h", frames=3)
    no_gt = type(seq)(seq.name, seq.intrinsics, seq.depth_m, seq.poses, seq.rgb, None)
    with pytest.raises(InputError, match="clean depth"):
        build_cache(no_gt, tmp_path, height=48, width=64, reference="truth")
