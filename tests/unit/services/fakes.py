"""Small fakes of the pure cores, for unit tests of node logic only."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from glareguard.camera import Intrinsics
from glareguard.errors import InputError
from glareguard.schemas.messages import Header, ReliabilityMap, RgbdFrame

K = Intrinsics(width=8, height=6, fx=5.0, fy=5.0, cx=4.0, cy=3.0, depth_scale=1000.0)
RID = "r1"


def frame(seq: int, depth_m: float = 1.0, stamp_ns: int | None = None) -> RgbdFrame:
    import time

    return RgbdFrame.from_metres(
        Header(robot_id=RID, seq=seq, stamp_ns=time.time_ns() if stamp_ns is None else stamp_ns),
        K,
        np.full(K.shape, depth_m, np.float32),
        np.eye(4),
        np.zeros((*K.shape, 3), np.uint8),
    )


def rmap(seq: int, value: float = 0.8, stamp_ns: int = 1, covers: int = 1) -> ReliabilityMap:
    """The map of frame ``seq``; ``stamp_ns`` is that frame's capture time (the wire contract)."""
    return ReliabilityMap.quantise(
        Header(robot_id=RID, seq=seq, stamp_ns=stamp_ns, timings_ms={"reliability.infer": 2.0}),
        np.full(K.shape, value, np.float32),
        "fake",
        0.3,
        covers_frames=covers,
    )


class FakeEstimator:
    """R = 0.75 everywhere; records what it was called with."""

    model_id = "fake-drm"
    tau_r = 0.3
    model_sha256 = "ab" * 32

    def __init__(self) -> None:
        self.calls: list[tuple[bool, bool]] = []
        self.prevs: list[Any] = []  # the previous depth it was given, per call
        self.set_up = False

    def setup(self) -> None:
        self.set_up = True

    def predict_wire(
        self, rgb: Any, depth: npt.NDArray[Any], depth_scale: float, prev: Any = None, bits: int = 8
    ) -> npt.NDArray[np.uint8] | npt.NDArray[np.uint16]:
        self.calls.append((rgb is not None, prev is not None))
        self.prevs.append(prev)
        top = 255 if bits == 8 else 65535
        return np.full(depth.shape, round(0.75 * top), np.uint8 if bits == 8 else np.uint16)


@dataclass
class FakeSnapshot:
    costs: npt.NDArray[np.uint8]
    origin_xy_m: tuple[float, float] = (-0.1, -0.1)
    resolution_m: float = 0.05
    low_reliability_ratio: float = 0.0
    smoothed_low_reliability_ratio: float = 0.0
    degraded: bool = False


@dataclass
class FakeEngine:
    """Costs are 254 where the mean reliability >= 0.5, else 0; ``fail_on`` seqs raise InputError."""

    updates: list[float] = field(default_factory=list)
    fail_next: bool = False
    degraded: bool = False

    ungated: list[bool] = field(default_factory=list)

    def update(
        self,
        depth_m: Any,
        T_world_camera: Any,
        reliability: Any = None,
        robot_xy_m: Any = None,
        ungated: bool = False,
    ) -> Any:
        if self.fail_next:
            self.fail_next = False
            raise InputError("depth has the wrong shape")
        if ungated and reliability is not None:
            raise InputError("ungated frames come without a reliability map")
        self.ungated.append(ungated)
        mean = 1.0 if reliability is None else float(np.mean(reliability))
        self.updates.append(mean)
        costs = np.full((4, 4), 254 if mean >= 0.5 else 0, np.uint8)
        return FakeSnapshot(
            costs,
            low_reliability_ratio=1.0 - mean,
            smoothed_low_reliability_ratio=0.6 if self.degraded else 0.1,
            degraded=self.degraded,
        )
