"""FramePairing: every frame leaves exactly once, in seq order, with its map or without one."""

from __future__ import annotations

import pytest

from glareguard.services.fusion.pairing import FramePairing, Released

PERIOD_NS = 33_333_333  # 30 Hz


def pairing(**kw: float) -> FramePairing[str, str]:
    return FramePairing(**kw)  # type: ignore[arg-type]


def frame(p: FramePairing[str, str], seq: int, t: float) -> None:
    p.add_frame(seq, f"f{seq}", t, stamp_ns=seq * PERIOD_NS)


def out(rs: list[Released[str, str]]) -> list[tuple[int, str | None, str]]:
    return [(r.seq, r.map, r.reason) for r in rs]


def test_in_order_maps_join_their_frames() -> None:
    p = pairing()
    for seq in range(3):
        frame(p, seq, 0.0)
        assert p.release(0.0) == []  # waits for its map
        p.add_map(seq, f"m{seq}")
        assert out(p.release(0.01)) == [(seq, f"m{seq}", "joined")]
    assert p.released["joined"] == 3 and p.pending == 0
    assert all(v == 0 for v in p.counters.values())


def test_map_before_frame_joins_when_the_frame_arrives() -> None:
    p = pairing()
    p.add_map(4, "m4")
    frame(p, 4, 0.0)
    assert out(p.release(0.0)) == [(4, "m4", "joined")]


def test_skipped_frames_go_without_reliability_as_soon_as_a_later_map_arrives() -> None:
    p = pairing()
    for seq in (1, 2, 3):
        frame(p, seq, 0.0)
    p.add_map(3, "m3")  # the reliability service served 3 and skipped 1 and 2
    assert out(p.release(0.001)) == [(1, None, "skipped"), (2, None, "skipped"), (3, "m3", "joined")]
    assert p.released["skipped"] == 2


def test_frames_a_map_covers_go_at_once_after_it_and_the_next_computed_one_waits() -> None:
    p = pairing(max_wait_s=1.0)
    for seq in (0, 1, 2):
        frame(p, seq, 0.0)
    assert p.release(0.0) == []  # 1 and 2 wait behind 0, whose map is not here yet
    p.add_map(0, "m0", covers=3)  # frame_stride 3: no maps for 1 and 2
    assert out(p.release(0.001)) == [(0, "m0", "joined"), (1, None, "covered"), (2, None, "covered")]
    frame(p, 3, 0.1)
    assert p.release(0.1) == []  # 3 is past the cover: its own map will come
    p.add_map(3, "m3", covers=3)
    assert out(p.release(0.11)) == [(3, "m3", "joined")]
    assert p.released["covered"] == 2 and p.counters["maps_late"] == 0


def test_a_late_covering_map_still_releases_the_frames_it_covers() -> None:
    p = pairing(max_wait_s=0.2)
    frame(p, 0, 0.0)
    assert out(p.release(0.25)) == [(0, None, "late")]
    frame(p, 1, 0.3)
    p.add_map(0, "m0", covers=2)  # counted late, yet it says 1 has no map coming
    assert out(p.release(0.3)) == [(1, None, "covered")]
    assert p.counters["maps_late"] == 1


def test_a_reset_forgets_the_cover_and_covers_must_be_positive() -> None:
    p = pairing(max_wait_s=1.0)
    frame(p, 10, 0.0)
    p.add_map(10, "m10", covers=4)
    p.release(0.0)
    p.add_frame(0, "new0", 0.1)  # a new stream: 11..13 of the old one mean nothing to it
    frame(p, 1, 0.1)
    assert p.release(0.1) == []
    with pytest.raises(ValueError, match="covers"):
        p.add_map(1, "m1", covers=0)


def test_late_map_frame_goes_at_its_deadline_and_the_map_is_counted_late() -> None:
    p = pairing(max_wait_s=0.15, wait_periods=2.0)
    frame(p, 0, 0.0)
    p.add_map(0, "m0")
    p.release(0.0)
    frame(p, 1, 1.0)  # the period estimate is now 1/30 s: the deadline is 2 periods
    assert p.deadline_s == pytest.approx(2 * PERIOD_NS / 1e9)
    assert p.next_deadline(1.0) == pytest.approx(p.deadline_s)
    assert p.release(1.06) == []  # not yet: 60 ms < 66.7 ms
    assert out(p.release(1.07)) == [(1, None, "late")]
    p.add_map(1, "m1")  # arrives after its frame was fused
    assert p.counters["maps_late"] == 1
    frame(p, 2, 1.1)
    p.add_map(2, "m2")
    assert out(p.release(1.1)) == [(2, "m2", "joined")]


def test_deadline_is_capped_by_max_wait_before_and_after_a_period_estimate() -> None:
    p = pairing(max_wait_s=0.05, wait_periods=2.0)
    assert p.deadline_s == 0.05 and p.next_deadline(0.0) is None
    frame(p, 0, 0.0)
    assert p.period_s is None and p.next_deadline(0.02) == pytest.approx(0.03)
    frame(p, 1, 0.0)  # 2 periods = 66.7 ms > the 50 ms cap
    assert p.deadline_s == 0.05


def test_bunched_stamps_never_shrink_the_deadline_below_min_wait() -> None:
    p = pairing(max_wait_s=0.15, wait_periods=2.0, min_wait_s=0.04)
    for seq in range(5):  # a recording replayed as fast as possible: stamps 1 ms apart
        p.add_frame(seq, f"f{seq}", 0.0, stamp_ns=seq * 1_000_000)
    assert p.period_s == pytest.approx(0.001) and p.deadline_s == 0.04
    assert p.release(0.039) == [] and len(p.release(0.04)) == 5


def test_frames_behind_a_waiting_head_wait_for_it() -> None:
    p = pairing(max_wait_s=0.1)
    frame(p, 5, 0.0)
    frame(p, 6, 0.02)
    p.add_map(6, "m6")  # 6's map is here, but 5 is older: 5 was skipped, so both go now, in order
    assert out(p.release(0.02)) == [(5, None, "skipped"), (6, "m6", "joined")]


def test_out_of_order_maps_never_reorder_the_costmaps() -> None:
    p = pairing()
    frame(p, 1, 0.0)
    frame(p, 2, 0.0)
    p.add_map(2, "m2")  # 2's map overtook 1's: 1 goes without (it looks skipped)
    assert out(p.release(0.0)) == [(1, None, "skipped"), (2, "m2", "joined")]
    p.add_map(1, "m1")  # the overtaken map arrives: counted late, dropped
    assert p.counters["maps_late"] == 1 and p.release(0.0) == []
    # a map that overtakes a frame whose own map is already here changes nothing
    frame(p, 3, 0.0)
    frame(p, 4, 0.0)
    p.add_map(4, "m4")
    p.add_map(3, "m3")
    assert out(p.release(0.0)) == [(3, "m3", "joined"), (4, "m4", "joined")]


def test_duplicate_maps_and_frames_are_counted_and_dropped() -> None:
    p = pairing()
    frame(p, 1, 0.0)
    frame(p, 1, 0.0)  # a second copy while the first waits
    p.add_map(1, "m1")
    p.add_map(1, "m1-again")  # while pending
    assert out(p.release(0.0)) == [(1, "m1", "joined")]
    p.add_map(1, "m1-third")  # after it joined
    frame(p, 1, 0.0)  # a second copy of the frame just released
    assert p.counters["maps_duplicate"] == 2 and p.counters["frames_duplicate"] == 2
    assert p.counters["maps_late"] == 0 and p.release(1.0) == []


def test_fallback_releases_every_frame_at_once_but_still_joins_a_map_that_is_here() -> None:
    p = pairing()
    frame(p, 1, 0.0)
    frame(p, 2, 0.0)
    p.add_map(2, "m2")
    frame(p, 3, 0.0)
    assert out(p.release(0.0, wait_for_maps=False)) == [
        (1, None, "fallback"),
        (2, "m2", "joined"),
        (3, None, "fallback"),
    ]


def test_a_stalled_consumer_releases_the_oldest_beyond_max_pending() -> None:
    p = pairing(max_pending=3, max_wait_s=10.0)
    for seq in range(5):
        frame(p, seq, 0.0)
    assert out(p.release(0.0)) == [(0, None, "overflow"), (1, None, "overflow")]
    assert p.pending == 3


def test_maps_whose_frames_never_came_are_dropped_not_kept() -> None:
    p = pairing(max_pending=4)
    for seq in range(10):  # maps for frames this consumer never saw
        p.add_map(seq, f"m{seq}")
    assert p.counters["maps_unjoined"] == 6
    frame(p, 9, 0.0)
    assert out(p.release(0.0)) == [(9, "m9", "joined")]
    assert p.counters["maps_unjoined"] == 9  # 6, 7 and 8 can never join now


def test_a_restarted_source_releases_the_old_stream_then_pairs_the_new_one() -> None:
    p = pairing(max_wait_s=1.0)
    frame(p, 100, 0.0)
    p.add_map(100, "m100")
    p.release(0.0)
    frame(p, 101, 0.0)
    frame(p, 102, 0.0)
    p.add_map(102, "m102-but-unreleased")
    p.add_map(101, "m101")
    p.add_frame(0, "new0", 0.5, stamp_ns=10 * PERIOD_NS)  # seq went back: a new stream
    assert out(p.release(0.5)) == [(101, "m101", "joined"), (102, "m102-but-unreleased", "joined")]
    assert p.counters["stream_resets"] == 1
    p.add_map(0, "new-m0")  # not late: it belongs to the new stream
    assert out(p.release(0.5)) == [(0, "new-m0", "joined")]
    assert p.counters["maps_late"] == 0


def test_old_stream_frames_without_maps_go_at_once_on_a_reset() -> None:
    p = pairing(max_wait_s=1.0)
    frame(p, 50, 0.0)
    p.add_frame(0, "new0", 0.1)
    assert out(p.release(0.1)) == [(50, None, "reset")]
    assert p.next_deadline(0.1) == pytest.approx(1.0)


def test_every_frame_is_released_exactly_once_under_mixed_input() -> None:
    """A long mixed stream: skips, late maps, duplicates, a dead spell; no seq lost or repeated."""
    p = pairing(max_wait_s=0.1, wait_periods=2.0, max_pending=8)
    got: list[int] = []
    t = 0.0
    for seq in range(300):
        t = seq / 30
        frame(p, seq, t)
        if seq % 7 == 3:
            pass  # skipped by the reliability service
        elif seq % 11 == 5:
            got += [r.seq for r in p.release(t + 0.2)]  # its map comes after the deadline
            p.add_map(seq, "late")
        elif 150 <= seq < 180:
            pass  # reliability dead for a second
        else:
            p.add_map(seq, "m")
            if seq % 13 == 0:
                p.add_map(seq, "dup")
        got += [r.seq for r in p.release(t + 0.01)]
    got += [r.seq for r in p.release(t + 1.0)]
    assert got == list(range(300))
    assert sum(p.released.values()) == 300 and p.pending == 0


@pytest.mark.parametrize(("factor", "deadline_s"), [(0.0, 2 * PERIOD_NS / 1e9), (1.5, 1.5 * 0.06)])
def test_the_deadline_grows_with_the_longest_recent_join_wait(factor: float, deadline_s: float) -> None:
    p = pairing(max_wait_s=0.3, wait_periods=2.0, latency_factor=factor)
    frame(p, 0, 0.0)
    frame(p, 1, 0.0)  # the period estimate: 1/30 s, so 2 periods = 66.7 ms
    p.add_map(0, "m0")
    assert out(p.release(0.06)) == [(0, "m0", "joined")]  # its map took 60 ms
    assert p.deadline_s == pytest.approx(deadline_s)
