from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from glareguard.services.fusion.raytrace import ray_cells, trace_ray


def _traced(
    r0: int,
    c0: int,
    r1: int,
    c1: int,
    include_end: bool,
    size: int = 12,
    stop: np.ndarray | None = None,
) -> set[tuple[int, int]]:
    out = np.zeros((size, size), np.uint8)
    layer = np.zeros((size, size), np.int8) if stop is None else stop
    trace_ray(r0, c0, r1, c1, include_end, out, 16, layer, stop is not None)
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


def test_a_ray_ends_before_the_first_occupied_cell_but_never_at_its_start() -> None:
    stop = np.full((12, 12), -1, np.int8)
    stop[3, 5] = 1  # occupied
    stop[3, 6] = 0  # free: no stop
    assert _traced(3, 3, 3, 9, True, stop=stop) == {(3, 3), (3, 4)}
    stop[3, 3] = 1  # the camera's own cell occupied: still cleared, the ray goes on to the next stop
    assert _traced(3, 3, 3, 9, True, stop=stop) == {(3, 3), (3, 4)}
    stop[3, 5] = 0
    assert _traced(3, 3, 3, 9, True, stop=stop) == {(3, c) for c in range(3, 10)}


@settings(max_examples=60, deadline=None)
@given(
    st.integers(-3, 14),
    st.integers(-3, 14),
    st.lists(st.tuples(st.integers(-20, 30), st.integers(-20, 30), st.booleans()), min_size=1, max_size=4),
    st.integers(0, 2**31 - 1),
)
def test_vectorised_stops_match_scalar(
    r0: int, c0: int, targets: list[tuple[int, int, bool]], seed: int
) -> None:
    stop = np.random.default_rng(seed).choice(np.array([-1, 0, 1], np.int8), (12, 12), p=[0.4, 0.45, 0.15])
    r1 = np.array([t[0] for t in targets])
    c1 = np.array([t[1] for t in targets])
    inc = np.array([t[2] for t in targets])
    rr, cc = ray_cells(r0, c0, r1, c1, inc, stop)
    ok = (rr >= 0) & (rr < 12) & (cc >= 0) & (cc < 12)
    want: set[tuple[int, int]] = set()
    for a, b, e in targets:
        want |= _traced(r0, c0, a, b, e, stop=stop)
    assert {(int(r), int(c)) for r, c in zip(rr[ok], cc[ok], strict=True)} == want
