"""frame_stride: auto. The smallest stride whose load fits the budget; up at once, down with a margin."""

from __future__ import annotations

import pytest

from glareguard.services.reliability.stride import StrideController

PERIOD_NS = 33_333_333  # 30 Hz


def feed(c: StrideController, cameras: tuple[str, ...], frames: int = 5) -> None:
    for i in range(frames):
        for cam in cameras:
            c.observe_frame(cam, i, i * PERIOD_NS)


def test_a_quiet_single_camera_stays_at_stride_one() -> None:
    c = StrideController(max_stride=3, budget_cores=0.6, alpha=1.0)
    feed(c, ("front",))
    assert c.rate_hz() == pytest.approx(30.0)
    assert c.observe_map(0.014) == 1  # 30 x 14 ms = 0.42 core
    assert c.load_cores(1) == pytest.approx(0.42)


@pytest.mark.parametrize(
    ("cameras", "t_map_s", "stride"),
    [(("a",), 0.014, 1), (("a", "b"), 0.014, 2), (("a", "b", "c"), 0.014, 3), (("a", "b", "c"), 0.0075, 2)],
)
def test_the_smallest_stride_that_fits(cameras: tuple[str, ...], t_map_s: float, stride: int) -> None:
    c = StrideController(max_stride=3, budget_cores=0.6, alpha=1.0)
    feed(c, cameras)
    assert c.observe_map(t_map_s) == stride
    assert c.load_cores(stride) <= 0.6 or stride == 3


def test_never_above_max_stride_even_when_nothing_fits() -> None:
    c = StrideController(max_stride=2, budget_cores=0.1, alpha=1.0)
    feed(c, ("a", "b", "c"))
    assert c.observe_map(0.05) == 2


def test_down_only_with_the_margin_and_up_at_once() -> None:
    c = StrideController(max_stride=3, budget_cores=0.6, alpha=1.0, margin=0.8)
    feed(c, ("a",))
    assert c.observe_map(0.030) == 2  # 0.9 core at 1: up
    assert c.observe_map(0.018) == 2  # 0.54 at 1 fits the budget but not 0.8 x budget = 0.48: stays
    assert c.observe_map(0.015) == 1  # 0.45 <= 0.48: down
    assert c.observe_map(0.021) == 2  # 0.63 > 0.6: up again at once


def test_the_map_time_is_averaged() -> None:
    c = StrideController(max_stride=3, budget_cores=0.6, alpha=0.5)
    feed(c, ("a",))
    c.observe_map(0.010)
    assert c.observe_map(0.028) == 1  # average 19 ms: 0.57 core, fits (28 ms alone would not)
    assert c.load_cores(1) == pytest.approx(0.57)


def test_a_camera_whose_stamps_go_back_restarts_its_rate() -> None:
    c = StrideController(max_stride=3, budget_cores=0.6)
    feed(c, ("a",))
    c.observe_frame("a", 0, 0)  # the source restarted
    assert c.rate_hz() == 0.0 and c.load_cores(1) is None


def test_frames_the_service_never_saw_still_count_toward_the_rate() -> None:
    c = StrideController(max_stride=3, budget_cores=0.6)
    for seq in (0, 3, 6, 9):  # it was busy: the ring kept every third frame
        c.observe_frame("a", seq, seq * PERIOD_NS)
    assert c.rate_hz() == pytest.approx(30.0)


@pytest.mark.parametrize(
    "kw",
    [
        {"max_stride": 0},
        {"budget_cores": 0.0},
        {"alpha": 0.0},
        {"alpha": 1.5},
        {"margin": 0.0},
        {"window": 1},
    ],
)
def test_bad_settings_are_refused(kw: dict[str, float]) -> None:
    args: dict[str, float] = {"max_stride": 3, "budget_cores": 0.6, **kw}
    with pytest.raises(ValueError):
        StrideController(**args)  # type: ignore[arg-type]


@pytest.mark.parametrize("t", [-0.001, float("nan"), float("inf")])
def test_bad_map_times_are_refused(t: float) -> None:
    c = StrideController(max_stride=3, budget_cores=0.6)
    with pytest.raises(ValueError):
        c.observe_map(t)
