"""Per-cell update rules of RGF: the public hook ``UpdateRule`` and the registry ``UPDATE_RULES``.

Everything before the update is the same for every rule (projection, gate, binning, rays, marking
wins; ``rgf.py`` steps 1-3). Each cell with evidence this frame then has its probability before the
frame, p (float32), and its evidence E (float64): the mean of w * obs over the obstacle endpoints it
keeps, or 0 for a cell that only had clearing evidence (floor hits, rays). A rule maps (p, E, lambda)
to the new p (float32); hysteresis follows on the same cells. Cells without evidence keep p (Eq. 4).

* ``paper`` (the default): Eq. 3, p <- lambda p + (1 - lambda) E. A cell seen only with reliability R
  settles at R, so R < T_on never marks it (docs/design.md section 3).
* ``rate``: reliability as the update *rate*, not the target. A marked cell moves towards obs = 1 at a
  speed scaled by its mean reliability, p <- p + (1 - lambda) Rbar (1 - p); a cleared cell gets the
  paper's p <- lambda p. Confident evidence converges as fast as the paper's rule with R = 1, uncertain
  evidence takes longer but is no longer capped. The gate (R < tau_R neither marks nor clears) is the
  paper's, so the rule needs ``rgf.mode`` ``weighted_gate`` (with ``gate_only`` E would be 1, not R).
  Rbar is read back from the paper's float32 update of the same frame,
  Rbar = clip((f32(lambda p + (1 - lambda) E) - lambda p) / (1 - lambda), 0, 1), and a cell counts as
  marked when Rbar > 1e-5: exactly the arithmetic of the first implementation (a subclass that ran
  the paper's kernel on a scratch map), kept so its evaluation results reproduce bit for bit.

Built-in rules carry a ``kernel_code`` that the numba kernel runs inline (``rule_step``); a rule with
``kernel_code == KERNEL_EXTERNAL`` (any object satisfying ``UpdateRule``) gets E from the kernel and runs
its own vectorised ``update``. ``update`` is also what the numpy reference backend calls; for the
built-ins it does the same floating-point operations as ``rule_step``, so both backends give identical
maps (tested).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numba
import numpy as np
import numpy.typing as npt

from glareguard.errors import InputError

if TYPE_CHECKING:
    from glareguard.services.fusion.settings import FusionSettings

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]

# Codes of the rules the numba kernel runs inline; KERNEL_EXTERNAL: the kernel only reports evidence.
KERNEL_EXTERNAL = -1
KERNEL_PAPER = 0
KERNEL_RATE = 1

# Below this, the Rbar read back from a float32 update is rounding noise of a cleared cell (~4e-7).
RATE_MARK_MIN = 1e-5


@runtime_checkable
class UpdateRule(Protocol):
    """The per-cell evidence/update rule of ``drm_rgf``: (p before, evidence E, lambda) -> p after."""

    @property
    def name(self) -> str:
        """Name in reports (and the ``UPDATE_RULES`` key of a built-in rule)."""
        ...

    @property
    def kernel_code(self) -> int:
        """``KERNEL_PAPER`` / ``KERNEL_RATE`` for the built-ins, ``KERNEL_EXTERNAL`` for any other rule."""
        ...

    def check(self, settings: FusionSettings) -> None:
        """Raise ``InputError`` if the rule cannot run with these settings."""
        ...

    def update(self, p: F32, evidence: F64, lambda_: float) -> F32:
        """New p of the cells with evidence: ``p`` float32 (n,), ``evidence`` float64 (n,) -> float32 (n,).

        Must return values in [0, 1] for p and E in [0, 1]; must not modify its inputs.
        """
        ...


@numba.njit(cache=True, nogil=True, inline="always")
def paper_step(p: float, e: float, lam: float) -> np.float32:
    """Eq. 3 for one cell (float64 arithmetic, float32 result)."""
    return np.float32(lam * p + (1.0 - lam) * e)


@numba.njit(cache=True, nogil=True, inline="always")
def rate_step(p: float, e: float, lam: float) -> np.float32:
    """The ``rate`` rule for one cell (see the module docstring for why Rbar is read back)."""
    pp = np.float32(lam * p + (1.0 - lam) * e)
    rbar = float((np.float64(pp) - lam * p) / (1.0 - lam))
    rbar = min(max(rbar, 0.0), 1.0)
    if rbar > RATE_MARK_MIN:
        return np.float32(p + (1.0 - lam) * rbar * (1.0 - p))
    return pp


@numba.njit(cache=True, nogil=True, inline="always")
def rule_step(code: int, p: float, e: float, lam: float) -> np.float32:
    """Dispatch of the built-in rules inside the kernel (``code`` is never ``KERNEL_EXTERNAL`` here)."""
    if code == KERNEL_RATE:
        return rate_step(p, e, lam)
    return paper_step(p, e, lam)


@dataclass(frozen=True)
class PaperRule:
    """Eq. 3 of the paper: p <- lambda p + (1 - lambda) E."""

    name: str = "paper"
    kernel_code: int = KERNEL_PAPER

    def check(self, settings: FusionSettings) -> None:
        """Runs with every ``rgf.mode``."""

    def update(self, p: F32, evidence: F64, lambda_: float) -> F32:
        """Vectorised ``paper_step``."""
        out: F32 = (lambda_ * p.astype(np.float64) + (1.0 - lambda_) * evidence).astype(np.float32)
        return out


@dataclass(frozen=True)
class RateRule:
    """Reliability scales the update rate: marked p <- p + (1 - lambda) Rbar (1 - p), cleared lambda p."""

    name: str = "rate"
    kernel_code: int = KERNEL_RATE

    def check(self, settings: FusionSettings) -> None:
        """Needs ``rgf.mode`` weighted_gate: E must be the cells' mean reliability."""
        if settings.rgf.mode != "weighted_gate":
            raise InputError(f"rule 'rate' builds on rgf.mode 'weighted_gate', got {settings.rgf.mode!r}")

    def update(self, p: F32, evidence: F64, lambda_: float) -> F32:
        """Vectorised ``rate_step``."""
        p64 = p.astype(np.float64)
        pp = (lambda_ * p64 + (1.0 - lambda_) * evidence).astype(np.float32)
        rbar = np.clip((pp.astype(np.float64) - lambda_ * p64) / (1.0 - lambda_), 0.0, 1.0)
        marked = (p64 + (1.0 - lambda_) * rbar * (1.0 - p64)).astype(np.float32)
        out: F32 = np.where(rbar > RATE_MARK_MIN, marked, pp)
        return out


PAPER = PaperRule()
RATE = RateRule()
UPDATE_RULES: dict[str, UpdateRule] = {PAPER.name: PAPER, RATE.name: RATE}
# Every named rule besides the paper's (the evaluation's Table VI variants).
VARIANTS: tuple[str, ...] = tuple(name for name in UPDATE_RULES if name != PAPER.name)


def get_rule(rule: UpdateRule | str) -> UpdateRule:
    """The rule named ``rule`` in ``UPDATE_RULES``, or ``rule`` itself if it is an ``UpdateRule``."""
    if isinstance(rule, str):
        try:
            return UPDATE_RULES[rule]
        except KeyError:
            raise InputError(
                f"unknown RGF update rule {rule!r}; choose one of {', '.join(UPDATE_RULES)}"
            ) from None
    if not isinstance(rule, UpdateRule):
        raise InputError(
            f"rule must be a name or an UpdateRule (name, kernel_code, check, update), got {rule!r}"
        )
    if rule.kernel_code not in (KERNEL_EXTERNAL, KERNEL_PAPER, KERNEL_RATE):
        raise InputError(f"rule {rule.name!r}: unknown kernel_code {rule.kernel_code}")
    return rule


def run_rule(rule: UpdateRule, p: F32, evidence: F64, lambda_: float) -> F32:
    """``rule.update`` on the cells with evidence; a rule other than a built-in is checked.

    ``p`` float32 (n,), ``evidence`` float64 (n,). A result of the wrong shape, or with a value that is
    not finite or outside [0, 1], raises ``InputError`` naming the rule (before anything is written).
    """
    out = rule.update(p, evidence, lambda_)
    if rule is PAPER or rule is RATE:
        return out
    arr = np.asarray(out)
    if arr.shape != p.shape:
        raise InputError(f"rule {rule.name!r} returned shape {arr.shape}, expected {p.shape}")
    if arr.size and not (np.all(np.isfinite(arr)) and arr.min() >= 0.0 and arr.max() <= 1.0):
        raise InputError(f"rule {rule.name!r} returned probabilities outside [0, 1] or not finite")
    res: F32 = arr.astype(np.float32, copy=False)
    return res
