"""The UpdateRule hook: built-in rules by hand, against the code before the hook, and custom rules."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, get_args

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from glareguard.errors import ConfigError, InputError
from glareguard.services.fusion.engine import METHODS, CostmapEngine
from glareguard.services.fusion.rules import (
    KERNEL_EXTERNAL,
    PAPER,
    RATE,
    UPDATE_RULES,
    UpdateRule,
    get_rule,
    paper_step,
    rate_step,
)
from glareguard.services.fusion.settings import FusionSettings, RgfRule

from .helpers import TINY, small_settings
from .test_kernels import _frames

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]
BEFORE = Path(__file__).with_name("data") / "rules_before.npz"


def _frozen_rate_update(p: F32, p_paper: F32, observed: npt.NDArray[np.bool_], lambda_: float) -> F32:
    """Verbatim copy of ``variants.rate_update`` before the hook (applied to the paper's float32 update)."""
    p64 = p.astype(np.float64)
    e = (p_paper.astype(np.float64) - lambda_ * p64) / (1.0 - lambda_)
    e = np.clip(e, 0.0, 1.0)
    marked = observed & (e > 1e-5)
    out = p.copy()
    out[observed] = p_paper[observed]
    new_marked = p64 + (1.0 - lambda_) * e * (1.0 - p64)
    out[marked] = new_marked[marked].astype(np.float32)
    return out


# -- the rules by hand ------------------------------------------------------------------------------


def test_paper_rule_hand_computed() -> None:
    p = np.array([0.5, 0.5, 0.739], np.float32)
    e = np.array([1.0, 0.0, 0.6], np.float64)
    out = PAPER.update(p, e, 0.85)
    assert out.dtype == np.float32
    # 0.85 * 0.5 + 0.15 = 0.575; cleared 0.425; 0.85 * 0.739 + 0.15 * 0.6 = 0.71815.
    np.testing.assert_allclose(out, [0.575, 0.425, 0.71815], atol=1e-6)
    assert paper_step(0.5, 1.0, 0.85) == out[0]


def test_rate_rule_hand_computed() -> None:
    p = np.array([0.5, 0.5, 0.4, 0.9], np.float32)
    e = np.array([0.6, 0.0, 1.0, 0.3], np.float64)
    out = RATE.update(p, e, 0.85)
    # Marked: p + 0.15 * Rbar * (1 - p): 0.5 + 0.15*0.6*0.5 = 0.545; 0.4 + 0.15*0.6 = 0.49;
    # 0.9 + 0.15*0.3*0.1 = 0.9045. Cleared: 0.85 * 0.5 = 0.425 (as the paper).
    np.testing.assert_allclose(out, [0.545, 0.425, 0.49, 0.9045], atol=1e-6)
    for i in range(p.size):
        assert rate_step(float(p[i]), float(e[i]), 0.85) == out[i]  # kernel scalar == vectorised


def test_rate_rule_marks_what_the_paper_caps() -> None:
    p_paper = np.full(1, 0.5, np.float32)
    p_rate = p_paper.copy()
    e = np.full(1, 0.6)  # above tau_R, below T_on
    for _ in range(60):
        p_paper = PAPER.update(p_paper, e, 0.85)
        p_rate = RATE.update(p_rate, e, 0.85)
    assert p_paper[0] == pytest.approx(0.6, abs=1e-3)
    assert p_rate[0] > 0.99


prob = st.floats(0.0, 1.0, width=32)


@settings(max_examples=60, deadline=None)
@given(
    p=hnp.arrays(np.float32, st.integers(0, 30), elements=prob),
    data=st.data(),
    lam=st.floats(0.0, 0.99),
)
def test_rules_match_scalar_kernels_and_the_frozen_formula(p: F32, data: st.DataObject, lam: float) -> None:
    e = data.draw(hnp.arrays(np.float64, p.shape, elements=st.one_of(st.just(0.0), st.floats(0.0, 1.0))))
    paper = PAPER.update(p, e, lam)
    rate = RATE.update(p, e, lam)
    assert paper.dtype == rate.dtype == np.float32 and rate.shape == p.shape
    assert np.all((rate >= 0.0) & (rate <= 1.0))
    np.testing.assert_array_equal(rate, _frozen_rate_update(p, paper, np.ones(p.shape, bool), lam))
    for i in range(p.size):
        assert paper_step(float(p[i]), float(e[i]), lam) == paper[i]
        assert rate_step(float(p[i]), float(e[i]), lam) == rate[i]


# -- the engine with a rule: same maps as the code before the hook -------------------------------


def _run(eng: CostmapEngine, z: Any) -> list[tuple[F32, np.ndarray, np.ndarray, tuple[float, float]]]:
    keep = set(z["keep"].tolist())
    out = []
    for i in range(len(z["depth_m"])):
        s = eng.update(z["depth_m"][i], z["T_world_camera"][i], z["reliability"][i])
        if i in keep:
            out.append((s.occupancy_prob, s.state, s.costs, s.origin_xy_m))
    return out


CASES = [
    ("default", "rate", (), "arg"),
    ("default", "rate", ("rgf.rule=rate",), "settings"),
    ("tau0", "rate", ("rgf.tau_r=0.0",), "arg"),
    ("paper", "paper", (), "default"),
]


@pytest.mark.parametrize("backend", ["numba", "numpy"])
@pytest.mark.parametrize("tag,rule,overrides,how", CASES)
def test_maps_identical_to_the_code_before_the_hook(
    tag: str, rule: str, overrides: tuple[str, ...], how: str, backend: str
) -> None:
    z = np.load(BEFORE)
    cfg = small_settings("ranges.mark_range_m=4.0", "ranges.clear_range_m=4.5", *overrides)
    eng = CostmapEngine(cfg, TINY, "drm_rgf", backend=backend, rule=rule if how == "arg" else None)  # type: ignore[arg-type]
    assert eng.rule is UPDATE_RULES[rule]
    for k, (p, state, costs, origin) in enumerate(_run(eng, z)):
        np.testing.assert_array_equal(p, z[f"{tag}_p"][k])
        np.testing.assert_array_equal(state, z[f"{tag}_state"][k])
        np.testing.assert_array_equal(costs, z[f"{tag}_costs"][k])
        assert origin == tuple(z[f"{tag}_origin"][k])
    # The fixture exercises the difference: the rate rule marks cells the paper's rule caps below T_on.
    assert (z["default_state"][-1] == 1).sum() > 10 and (z["paper_state"][-1] == 1).sum() == 0


@pytest.mark.parametrize("mode", ["weighted_gate"])
def test_rate_rule_numba_and_numpy_identical_on_random_frames(mode: str) -> None:
    cfg = small_settings(f"rgf.mode={mode}", "rgf.rule=rate", "ranges.mark_range_m=4.0")
    a = CostmapEngine(cfg, TINY, backend="numba")
    b = CostmapEngine(cfg, TINY, backend="numpy")
    for depth, rel, pose in _frames(11, 10):
        sa, sb = a.update(depth, pose, rel), b.update(depth, pose, rel)
        np.testing.assert_array_equal(sa.occupancy_prob, sb.occupancy_prob)
        np.testing.assert_array_equal(sa.state, sb.state)
        np.testing.assert_array_equal(sa.costs, sb.costs)
    assert np.count_nonzero(sa.state >= 0) > 50


# -- custom rules through the hook ------------------------------------------------------------------


@dataclass(frozen=True)
class WrappedRule:
    """A rule the kernel does not know: it runs ``inner.update`` from Python (KERNEL_EXTERNAL)."""

    inner: UpdateRule
    name: str = "wrapped"
    kernel_code: int = KERNEL_EXTERNAL
    calls: list[int] | None = None

    def check(self, settings: FusionSettings) -> None:
        self.inner.check(settings)

    def update(self, p: F32, evidence: F64, lambda_: float) -> F32:
        if self.calls is not None:
            self.calls.append(p.size)
        return self.inner.update(p, evidence, lambda_)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
@pytest.mark.parametrize("inner", [PAPER, RATE])
def test_external_rule_gives_the_builtin_maps(inner: UpdateRule, backend: str) -> None:
    cfg = small_settings("ranges.mark_range_m=4.0")
    calls: list[int] = []
    builtin = CostmapEngine(cfg, TINY, backend=backend, rule=inner)
    custom = CostmapEngine(cfg, TINY, backend=backend, rule=WrappedRule(inner, calls=calls))
    for depth, rel, pose in _frames(5, 8):
        sa, sb = builtin.update(depth, pose, rel), custom.update(depth, pose, rel)
        np.testing.assert_array_equal(sa.occupancy_prob, sb.occupancy_prob)
        np.testing.assert_array_equal(sa.state, sb.state)
        np.testing.assert_array_equal(sa.costs, sb.costs)
    assert len(calls) == 8 and sum(calls) > 0  # the custom update really ran, once per frame
    assert np.count_nonzero(sb.state >= 0) > 50


@dataclass(frozen=True)
class ConstantRule:
    """Sets every cell with evidence to ``value`` (a deliberately odd rule)."""

    value: float
    name: str = "constant"
    kernel_code: int = KERNEL_EXTERNAL

    def check(self, settings: FusionSettings) -> None:
        pass

    def update(self, p: F32, evidence: F64, lambda_: float) -> F32:
        return np.full(p.shape, self.value, np.float32)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_custom_rule_sets_only_observed_cells(backend: str) -> None:
    eng = CostmapEngine(small_settings(), TINY, backend=backend, rule=ConstantRule(0.9))
    depth, rel, pose = _frames(3, 1)[0]
    snap = eng.update(depth, pose, rel)
    seen = snap.state != -1
    assert seen.sum() > 20
    assert np.all(snap.occupancy_prob[seen] == np.float32(0.9)) and np.all(snap.state[seen] == 1)
    assert np.all(snap.occupancy_prob[~seen] == 0.5)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
@pytest.mark.parametrize("value", [1.5, -0.1, float("nan")])
def test_custom_rule_with_bad_output_raises(backend: str, value: float) -> None:
    eng = CostmapEngine(small_settings(), TINY, backend=backend, rule=ConstantRule(value))
    depth, rel, pose = _frames(3, 1)[0]
    with pytest.raises(InputError, match="constant"):
        eng.update(depth, pose, rel)
    assert np.all(eng._p == 0.5)  # the rule's output was refused before anything was written


@dataclass(frozen=True)
class WrongShapeRule(ConstantRule):
    def update(self, p: F32, evidence: F64, lambda_: float) -> F32:
        return np.zeros(p.size + 1, np.float32)


def test_custom_rule_with_wrong_shape_raises() -> None:
    eng = CostmapEngine(small_settings(), TINY, rule=WrongShapeRule(0.0))
    depth, rel, pose = _frames(3, 1)[0]
    with pytest.raises(InputError, match="shape"):
        eng.update(depth, pose, rel)


# -- choosing a rule ----------------------------------------------------------------------------------


def test_paper_rule_is_the_default() -> None:
    assert FusionSettings().rgf.rule == "paper"
    assert CostmapEngine(FusionSettings(), TINY).rule is PAPER
    assert set(get_args(RgfRule)) == set(UPDATE_RULES)
    assert get_rule("rate") is RATE and get_rule(RATE) is RATE


def test_baselines_use_the_paper_rule() -> None:
    cfg = small_settings("rgf.rule=rate")  # rgf settings steer drm_rgf only, like rgf.mode
    for method in METHODS[1:]:
        assert CostmapEngine(cfg, TINY, method).rule is PAPER
        with pytest.raises(InputError, match="drm_rgf only"):
            CostmapEngine(small_settings(), TINY, method, rule="rate")
        assert CostmapEngine(small_settings(), TINY, method, rule="paper").rule is PAPER


def test_bad_rules() -> None:
    with pytest.raises(InputError, match="unknown RGF update rule"):
        CostmapEngine(small_settings(), TINY, rule="nope")
    with pytest.raises(InputError, match="weighted_gate"):
        CostmapEngine(small_settings("rgf.mode=gate_only"), TINY, rule="rate")
    with pytest.raises(InputError, match="weighted_gate"):
        CostmapEngine(small_settings("rgf.mode=weighted_only", "rgf.rule=rate"), TINY)
    with pytest.raises(InputError, match="UpdateRule"):
        CostmapEngine(small_settings(), TINY, rule=object())  # type: ignore[arg-type]
    with pytest.raises(InputError, match="kernel_code"):
        CostmapEngine(small_settings(), TINY, rule=WrappedRule(PAPER, kernel_code=7))
    with pytest.raises(ConfigError):
        small_settings("rgf.rule=nope")
