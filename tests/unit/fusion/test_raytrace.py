from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from glareguard.services.fusion.raytrace import ray_cells, trace_ray


def _traced(r0: int, c0: int, r1: int, c1: int, include_end: bool, size: int = 12) -> set[tuple[int, int]]:
    out = np.zeros((size, size), np.uint8)
    trace_ray(r0, c0, r1, c1, include_end, out, 16)
    return {(int(r), int(c)) for r, c in zip(*np.nonzero(out), strict=True)}


def test_hand_computed_ray() -> None:
    # (0,0) -> (2,5): n = 5, rows round(2k/5) for k = 0..4 -> 0, 0, 1, 1, 2 (half up at k=... none)
    assert _traced(0, 0, 2, 5, False) == {(0, 0), (0, 1), (1, 2), (1, 3), (2, 4)}
    assert _traced(0, 0, 2, 5, True) == {(0, 0), (0, 1), (1, 2), (1, 3), (2, 4), (2, 5)}


def test_axis_ray_and_zero_length() -> None:
    assert _traced(3, 3, 3, 7, False) == {(3, 3), (3, 4), (3, 5), (3, 6)}
    assert _traced(3, 3, 3, 3, False) == set()
    assert _traced(3, 3, 3, 3, True) == {(3, 3)}


def test_cells_outside_the_window_are_skipped() -> None:
    assert _traced(1, 1, 1, -5, True) == {(1, 1), (1, 0)}


@settings(max_examples=60, deadline=None)
@given(st.integers(-3, 14), st.integers(-3, 14), st.integers(-20, 30), st.integers(-20, 30), st.booleans())
def test_vectorised_matches_scalar(r0: int, c0: int, r1: int, c1: int, include_end: bool) -> None:
    rr, cc = ray_cells(r0, c0, np.array([r1]), np.array([c1]), np.array([include_end]))
    ok = (rr >= 0) & (rr < 12) & (cc >= 0) & (cc < 12)
    assert {(int(r), int(c)) for r, c in zip(rr[ok], cc[ok], strict=True)} == _traced(
        r0, c0, r1, c1, include_end
    )
