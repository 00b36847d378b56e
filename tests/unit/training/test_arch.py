"""Table I counts from the pure-Python architecture description (no torch)."""

from __future__ import annotations

import pytest

from glareguard.training.arch import PAPER_WEIGHTS, conv_specs, count_gflops, count_macs, count_weights


def test_weights_match_hand_count() -> None:
    stem = 5 * 16 * 9
    enc = (16 * 9 + 16 * 32) + (32 * 9 + 32 * 64) + (64 * 9 + 64 * 96) + (96 * 9 + 96 * 128)
    dec = (224 * 9 + 224 * 96) + (160 * 9 + 160 * 64) + (96 * 9 + 96 * 32) + (48 * 9 + 48 * 16)
    head = 16
    assert stem == 720 and enc == 22_864  # the paper's Table I rows
    assert count_weights(5) == stem + enc + dec + head == 63_936
    assert abs(count_weights(5) - PAPER_WEIGHTS) / PAPER_WEIGHTS <= 0.05


def test_rgbd_only_variant_drops_one_stem_channel() -> None:
    assert count_weights(4) == 63_936 - 16 * 9


def test_gflops_at_320x240() -> None:
    # hand sum of MACs per stage: stem 76800*720, enc at 1/2..1/16, dec at 1/8..1, head 76800*16
    macs = (
        76800 * 720
        + 19200 * 656
        + 4800 * 2336
        + 1200 * 6720
        + 300 * 13152
        + 1200 * 23520
        + 4800 * 11680
        + 19200 * 3936
        + 76800 * 1200
        + 76800 * 16
    )
    assert count_macs(5, 240, 320) == macs
    assert count_gflops(5) == pytest.approx(0.689, abs=5e-4)


@pytest.mark.parametrize(("h", "w"), [(240, 321), (250, 320), (8, 16)])
def test_bad_sizes_rejected(h: int, w: int) -> None:
    with pytest.raises(ValueError):
        count_macs(5, h, w)


def test_spec_order_and_names() -> None:
    names = [s.name for s in conv_specs()]
    assert names[0] == "stem" and names[-1] == "head"
    assert names[1:3] == ["enc1.dw", "enc1.pw"] and "dec3.pw" in names
