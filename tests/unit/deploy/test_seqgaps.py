"""Sequence-gap accounting: hand-worked sequences and a property check."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from glareguard.deploy.seqgaps import SeqTracker


def test_in_order_stream_has_no_gaps() -> None:
    t = SeqTracker()
    assert [t.push(s) for s in range(5, 10)] == [0, 0, 0, 0, 0]
    assert (t.received, t.missing, t.gap_events, t.first_seq, t.last_seq) == (5, 0, 0, 5, 9)


def test_gaps_duplicates_and_resets_are_told_apart() -> None:
    t = SeqTracker()
    # 0 1 [2 3 4 missing] 5 5(dup) 6 [7 missing] 8 | restart: 0 1
    out = [t.push(s) for s in (0, 1, 5, 5, 6, 8, 0, 1)]
    assert out == [0, 0, 3, 0, 0, 1, 0, 0]
    assert t.missing == 4
    assert t.gap_events == 2
    assert t.largest_gap == 3
    assert t.duplicates == 1
    assert t.resets == 1
    assert t.gaps == [(1, 3), (6, 1)]
    d = t.as_dict()
    assert d["gaps"] == [[1, 3], [6, 1]] and "keep_gaps" not in d


def test_negative_seq_is_refused() -> None:
    with pytest.raises(ValueError):
        SeqTracker().push(-1)


def test_only_the_newest_gaps_are_listed_but_all_are_counted() -> None:
    t = SeqTracker(keep_gaps=2)
    for s in (0, 2, 4, 6, 8):
        t.push(s)
    assert t.missing == 4 and t.gap_events == 4
    assert t.gaps == [(4, 1), (6, 1)]


@given(st.lists(st.integers(0, 10_000), min_size=1, max_size=200, unique=True))
def test_missing_equals_span_minus_received_for_increasing_streams(values: list[int]) -> None:
    seqs = sorted(values)
    t = SeqTracker()
    for s in seqs:
        t.push(s)
    assert t.missing == (seqs[-1] - seqs[0] + 1) - len(seqs)
