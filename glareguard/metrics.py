"""The one metrics module: depth corruption, costmap correctness and reliability-map quality.

Every definition lives here once, in the docstrings, and ``DEFINITIONS`` carries the printable text.
Pure numpy; all functions validate shapes and raise ``InputError`` on malformed input.

Depth (Table III), over pixels whose reference depth D* lies in [0.17, 10] m:
  hole rate   = share of those pixels with no valid measured depth (D = 0 or outside the range);
  spike rate  = share of those pixels that are valid with |D - D*| > max(0.05 m, 0.05 D*);
  RMSE        = sqrt(mean (D - D*)^2) over the valid ones.
Costmap (docs/design.md section 4), on the hysteresis state layer (-1 unknown, 0 free, 1 occupied) in the
reference map's frame, inside the evaluation region (cells the clean reference depth observes):
  FOR  = occupied cells / reference-free cells;  FSR = free cells / reference-free cells, where
         reference-free cells within one cell (8-neighbourhood) of a reference obstacle are left out;
  obstacle recall = reference-occupied cells with an occupied cell within one cell / reference-occupied.
Reliability: the positive class is a corrupted pixel (``corrupted_mask``), scored by 1 - R;
  AUPRC = average precision (step-wise area under the precision-recall curve); F1 at a threshold t
  predicts corrupted when 1 - R >= t.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from glareguard.camera import Intrinsics, backproject, camera_to_world, check_pose
from glareguard.errors import InputError

RANGE_MIN_M = 0.17
RANGE_MAX_M = 10.0
SPIKE_ABS_M = 0.05
SPIKE_REL = 0.05

DEFINITIONS: dict[str, str] = {
    "hole_rate": "share of pixels with reference depth in [0.17, 10] m whose measured depth is missing (0 or out of range)",
    "spike_rate": "share of those pixels with valid depth and |D - D*| > max(0.05 m, 0.05 D*)",
    "rmse_m": "sqrt(mean((D - D*)^2)) over the valid pixels among them",
    "FOR": "occupied / reference-free cells in the evaluation region (free cells within 1 cell of an obstacle excluded)",
    "FSR": "free / reference-free cells in the evaluation region (same exclusion)",
    "obstacle_recall": "reference-occupied cells in the region with an occupied cell within 1 cell / reference-occupied",
    "AUPRC": "average precision of 1 - R for corrupted pixels (missing or spike vs reference depth)",
    "F1": "F1 of predicting corrupted where 1 - R >= threshold",
}


def _pair(
    a: npt.ArrayLike, b: npt.ArrayLike, names: tuple[str, str]
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    x, y = np.asarray(a), np.asarray(b)
    if x.shape != y.shape:
        raise InputError(f"{names[0]} and {names[1]} must have the same shape, got {x.shape} and {y.shape}")
    if x.ndim < 1 or x.size == 0:
        raise InputError(f"{names[0]} must be a non-empty array")
    x64, y64 = x.astype(np.float64), y.astype(np.float64)
    if not (np.all(np.isfinite(x64)) and np.all(np.isfinite(y64))):
        raise InputError(f"{names[0]} and {names[1]} must be finite")
    return x64, y64


# ------------------------------------------------------------------------------------ depth
@dataclass(frozen=True)
class DepthStats:
    """Counts behind the depth metrics; add two with ``+`` to pool frames."""

    n_ref: int
    n_hole: int
    n_spike: int
    n_valid: int
    sum_sq_m2: float

    def __add__(self, other: DepthStats) -> DepthStats:
        return DepthStats(
            self.n_ref + other.n_ref,
            self.n_hole + other.n_hole,
            self.n_spike + other.n_spike,
            self.n_valid + other.n_valid,
            self.sum_sq_m2 + other.sum_sq_m2,
        )

    @property
    def hole_rate(self) -> float:
        return self.n_hole / self.n_ref if self.n_ref else float("nan")

    @property
    def spike_rate(self) -> float:
        return self.n_spike / self.n_ref if self.n_ref else float("nan")

    @property
    def rmse_m(self) -> float:
        return float(np.sqrt(self.sum_sq_m2 / self.n_valid)) if self.n_valid else float("nan")


EMPTY_DEPTH_STATS = DepthStats(0, 0, 0, 0, 0.0)


def _depth_masks(
    depth_m: npt.ArrayLike, ref_m: npt.ArrayLike
) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_], npt.NDArray[np.float64]]:
    d, r = _pair(depth_m, ref_m, ("depth_m", "ref_m"))
    if np.any(d < 0) or np.any(r < 0):
        raise InputError("depth must be >= 0 (0 = no measurement)")
    in_ref = (r >= RANGE_MIN_M) & (r <= RANGE_MAX_M)
    valid = in_ref & (d >= RANGE_MIN_M) & (d <= RANGE_MAX_M)
    return in_ref, valid, np.abs(d - r)


def depth_corruption_stats(depth_m: npt.ArrayLike, ref_m: npt.ArrayLike) -> DepthStats:
    """Counts for hole rate, spike rate and RMSE of ``depth_m`` against the reference ``ref_m``.

    Both arrays are depth in metres of the same shape, 0 = no measurement. Only pixels with reference
    depth in [0.17, 10] m count. A hole is such a pixel with no valid depth (0 or outside [0.17, 10]);
    a spike is a valid pixel with |D - D*| > max(0.05 m, 0.05 D*); RMSE is over the valid pixels.
    """
    in_ref, valid, err = _depth_masks(depth_m, ref_m)
    r = np.asarray(ref_m, np.float64)
    spike = valid & (err > np.maximum(SPIKE_ABS_M, SPIKE_REL * r))
    return DepthStats(
        n_ref=int(in_ref.sum()),
        n_hole=int((in_ref & ~valid).sum()),
        n_spike=int(spike.sum()),
        n_valid=int(valid.sum()),
        sum_sq_m2=float(np.sum(err[valid] ** 2)),
    )


def hole_rate(depth_m: npt.ArrayLike, ref_m: npt.ArrayLike) -> float:
    """Share of reference-valid pixels (D* in [0.17, 10] m) with no valid measured depth."""
    return depth_corruption_stats(depth_m, ref_m).hole_rate


def spike_rate(depth_m: npt.ArrayLike, ref_m: npt.ArrayLike) -> float:
    """Share of reference-valid pixels with valid depth and |D - D*| > max(0.05 m, 0.05 D*)."""
    return depth_corruption_stats(depth_m, ref_m).spike_rate


def depth_rmse(depth_m: npt.ArrayLike, ref_m: npt.ArrayLike) -> float:
    """Root mean squared error (m) over valid pixels whose reference depth lies in [0.17, 10] m."""
    return depth_corruption_stats(depth_m, ref_m).rmse_m


def corrupted_mask(
    depth_m: npt.ArrayLike, ref_m: npt.ArrayLike
) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
    """``(corrupted, evaluable)`` bool masks: the label for reliability metrics.

    ``evaluable`` = reference depth in [0.17, 10] m; ``corrupted`` = evaluable and (a hole or a spike)
    as defined in ``depth_corruption_stats``. Pixels outside ``evaluable`` are never corrupted.
    """
    in_ref, valid, err = _depth_masks(depth_m, ref_m)
    r = np.asarray(ref_m, np.float64)
    spike = valid & (err > np.maximum(SPIKE_ABS_M, SPIKE_REL * r))
    return in_ref & (~valid | spike), in_ref


# ---------------------------------------------------------------------------------- costmaps
def _check_grids(
    state: npt.ArrayLike, reference_occupied: npt.ArrayLike, region: npt.ArrayLike | None
) -> tuple[npt.NDArray[np.int8], npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
    s = np.asarray(state)
    ref = np.asarray(reference_occupied)
    if s.ndim != 2:
        raise InputError(f"state must be 2-D (rows, cols), got shape {s.shape}")
    if ref.shape != s.shape:
        raise InputError(f"reference_occupied must have the shape of state {s.shape}, got {ref.shape}")
    if ref.dtype != np.bool_:
        raise InputError(f"reference_occupied must be bool, got {ref.dtype}")
    if not np.all(np.isin(s, (-1, 0, 1))):
        raise InputError("state values must be -1 (unknown), 0 (free) or 1 (occupied)")
    if region is None:
        reg = np.ones(s.shape, bool)
    else:
        reg = np.asarray(region)
        if reg.shape != s.shape or reg.dtype != np.bool_:
            raise InputError(f"region must be bool of shape {s.shape}, got {reg.dtype} {reg.shape}")
    return s.astype(np.int8), ref, reg


def dilate1(mask: npt.NDArray[np.bool_]) -> npt.NDArray[np.bool_]:
    """Binary dilation by one cell in the 8-neighbourhood (3x3 square), no wrap-around."""
    p = np.pad(mask, 1)
    out = np.zeros_like(mask)
    rows, cols = mask.shape
    for dr in (0, 1, 2):
        for dc in (0, 1, 2):
            out |= p[dr : dr + rows, dc : dc + cols]
    return out


def _free_eval_cells(ref: npt.NDArray[np.bool_], reg: npt.NDArray[np.bool_]) -> npt.NDArray[np.bool_]:
    return reg & ~ref & ~dilate1(ref)


def false_obstacle_rate(
    state: npt.ArrayLike, reference_occupied: npt.ArrayLike, region: npt.ArrayLike | None = None
) -> float:
    """FOR: occupied cells among the reference-free cells of the evaluation region.

    ``state`` int (rows, cols): -1 unknown, 0 free, 1 occupied (hysteresis layer, before inflation);
    ``reference_occupied`` bool (rows, cols) in the same frame; ``region`` bool (rows, cols), the cells
    the clean reference depth observes (None = all). Reference-free cells within one cell (8-neighbour)
    of a reference obstacle are excluded (quantisation tolerance). NaN when no cell qualifies.
    """
    s, ref, reg = _check_grids(state, reference_occupied, region)
    cells = _free_eval_cells(ref, reg)
    n = int(cells.sum())
    return float((cells & (s == 1)).sum() / n) if n else float("nan")


def free_space_recall(
    state: npt.ArrayLike, reference_occupied: npt.ArrayLike, region: npt.ArrayLike | None = None
) -> float:
    """FSR: free cells (state 0) among the reference-free cells of the region (same exclusion as FOR).

    Unknown cells count against FSR: leaving observable space unknown is a loss.
    """
    s, ref, reg = _check_grids(state, reference_occupied, region)
    cells = _free_eval_cells(ref, reg)
    n = int(cells.sum())
    return float((cells & (s == 0)).sum() / n) if n else float("nan")


def obstacle_recall(
    state: npt.ArrayLike, reference_occupied: npt.ArrayLike, region: npt.ArrayLike | None = None
) -> float:
    """Reference-occupied cells of the region that have an occupied cell within one cell (3x3)."""
    s, ref, reg = _check_grids(state, reference_occupied, region)
    cells = ref & reg
    n = int(cells.sum())
    return float((cells & dilate1(s == 1)).sum() / n) if n else float("nan")


def align_grid(
    values: npt.ArrayLike,
    origin_xy_m: tuple[float, float],
    resolution_m: float,
    target_origin_xy_m: tuple[float, float],
    target_shape: tuple[int, int],
    fill: int | float | bool = -1,
) -> npt.NDArray[np.generic]:
    """Paste a grid (e.g. a rolling costmap window) into a target grid frame of the same resolution.

    Origins are the outer corners of cell (0, 0); they must differ by a whole number of cells (within
    1 % of a cell). Cells outside ``values`` are ``fill``.
    """
    v = np.asarray(values)
    if v.ndim != 2:
        raise InputError(f"values must be 2-D, got shape {v.shape}")
    if resolution_m <= 0:
        raise InputError(f"resolution_m must be positive, got {resolution_m}")
    off = (
        (origin_xy_m[0] - target_origin_xy_m[0]) / resolution_m,
        (origin_xy_m[1] - target_origin_xy_m[1]) / resolution_m,
    )
    oc, orow = round(off[0]), round(off[1])
    if abs(off[0] - oc) > 0.01 or abs(off[1] - orow) > 0.01:
        raise InputError(
            f"grid origins {origin_xy_m} and {target_origin_xy_m} are not cell-aligned at {resolution_m} m"
        )
    out = np.full(target_shape, fill, dtype=v.dtype)
    rows, cols = v.shape
    r0, c0 = max(orow, 0), max(oc, 0)
    r1, c1 = min(orow + rows, target_shape[0]), min(oc + cols, target_shape[1])
    if r1 > r0 and c1 > c0:
        out[r0:r1, c0:c1] = v[r0 - orow : r1 - orow, c0 - oc : c1 - oc]
    return out


def observed_cells(
    depth_gt_m: npt.ArrayLike,
    T_world_camera: npt.NDArray[np.float64],
    intrinsics: Intrinsics,
    origin_xy_m: tuple[float, float],
    shape: tuple[int, int],
    resolution_m: float,
    range_max_m: float = 5.0,
    stride: int = 4,
) -> npt.NDArray[np.bool_]:
    """Cells an ideal sensor observes in one frame: the evaluation region (OR it over a trajectory).

    For every ``stride``-th pixel with reference depth in [0.17, 10] m, the ground-plane segment from
    the camera to the endpoint (clipped at ``range_max_m`` horizontally) is traced at half-cell steps;
    the cells it crosses and the endpoint's cell (if within range) are observed.
    """
    d = np.asarray(depth_gt_m, np.float64)
    if d.shape != intrinsics.shape:
        raise InputError(f"depth_gt_m must have shape {intrinsics.shape}, got {d.shape}")
    check_pose(T_world_camera)
    if stride < 1:
        raise InputError(f"stride must be >= 1, got {stride}")
    out = np.zeros(shape, bool)
    pc = backproject(d, intrinsics, (d >= RANGE_MIN_M) & (d <= RANGE_MAX_M), stride)
    if pc.shape[1] == 0:
        return out
    pw = camera_to_world(pc, T_world_camera)
    cam = np.asarray(T_world_camera, np.float64)[:2, 3]
    vec = pw[:2] - cam[:, None]
    dist = np.hypot(vec[0], vec[1])
    scale = np.minimum(1.0, range_max_m / np.maximum(dist, 1e-9))
    reach = dist * scale
    n_steps = int(np.ceil(reach.max() / (0.5 * resolution_m))) + 1
    fr = np.linspace(0.0, 1.0, n_steps)
    xs = cam[0] + vec[0][None, :] * scale[None, :] * fr[:, None]
    ys = cam[1] + vec[1][None, :] * scale[None, :] * fr[:, None]
    cols = np.floor((xs - origin_xy_m[0]) / resolution_m).astype(np.int64).ravel()
    rows = np.floor((ys - origin_xy_m[1]) / resolution_m).astype(np.int64).ravel()
    inside = (rows >= 0) & (rows < shape[0]) & (cols >= 0) & (cols < shape[1])
    out[rows[inside], cols[inside]] = True
    return out


# ------------------------------------------------------------------------------- reliability
def _scores_labels(
    scores: npt.ArrayLike, labels: npt.ArrayLike
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
    s = np.asarray(scores, np.float64).ravel()
    lab = np.asarray(labels)
    if lab.dtype != np.bool_:
        raise InputError(f"labels must be bool, got {lab.dtype}")
    lab = lab.ravel()
    if s.shape != lab.shape or s.size == 0:
        raise InputError(f"scores and labels must be non-empty with equal sizes, got {s.size} and {lab.size}")
    if not np.all(np.isfinite(s)):
        raise InputError("scores must be finite")
    return s, lab


def auprc(scores: npt.ArrayLike, labels: npt.ArrayLike) -> float:
    """Average precision: sum over thresholds of (R_k - R_{k-1}) P_k, thresholds at each distinct score.

    ``scores`` (higher = more likely positive; use 1 - R for corrupted pixels), ``labels`` bool of the
    same size. Ties are one threshold. NaN when there is no positive.
    """
    s, lab = _scores_labels(scores, labels)
    n_pos = int(lab.sum())
    if n_pos == 0:
        return float("nan")
    order = np.argsort(-s, kind="mergesort")
    s_sorted, l_sorted = s[order], lab[order]
    tp = np.cumsum(l_sorted)
    fp = np.cumsum(~l_sorted)
    last = np.r_[np.flatnonzero(np.diff(s_sorted) != 0), s_sorted.size - 1]  # end of each tie group
    precision = tp[last] / (tp[last] + fp[last])
    recall = tp[last] / n_pos
    prev = np.r_[0.0, recall[:-1]]
    return float(np.sum((recall - prev) * precision))


def f1_at(scores: npt.ArrayLike, labels: npt.ArrayLike, threshold: float) -> float:
    """F1 = 2PR / (P + R) of predicting positive where score >= ``threshold`` (0 when undefined)."""
    s, lab = _scores_labels(scores, labels)
    pred = s >= threshold
    tp = int((pred & lab).sum())
    fp = int((pred & ~lab).sum())
    fn = int((~pred & lab).sum())
    return 2 * tp / (2 * tp + fp + fn) if tp else 0.0


def best_f1(scores: npt.ArrayLike, labels: npt.ArrayLike) -> tuple[float, float]:
    """``(f1, threshold)``: the highest F1 over thresholds at the distinct scores (the highest such threshold on ties)."""
    s, lab = _scores_labels(scores, labels)
    n_pos = int(lab.sum())
    if n_pos == 0:
        return 0.0, float("inf")
    order = np.argsort(-s, kind="mergesort")
    s_sorted, l_sorted = s[order], lab[order]
    tp = np.cumsum(l_sorted)
    fp = np.cumsum(~l_sorted)
    last = np.r_[np.flatnonzero(np.diff(s_sorted) != 0), s_sorted.size - 1]
    f1 = 2 * tp[last] / (tp[last] + fp[last] + n_pos)
    k = int(np.argmax(f1))
    return float(f1[k]), float(s_sorted[last[k]])


# ----------------------------------------------------------------- real frames: calibration, counts
# The real-sensor check (``glareguard model eval-real``): a reference depth D_ref per view, no clean
# simulator depth. Its definitions live here with the others.
REAL_TOL_M = 0.02
COUNT_ABS_TOL_M = 0.01
COUNT_REL_TOL = 0.02
ECE_BINS = 10

DEFINITIONS.update(
    {
        "wrong_while_valid": (
            "valid raw and reference depth (both in [0.17, 10] m) with |D - D_ref| > 0.02 m; the "
            "AUPRC of 1 - R (and of the heuristic) ranks these among all such valid pixels"
        ),
        "ECE": (
            "expected calibration error of R as P(depth within 0.02 m of D_ref), over pixels with "
            "reference depth in [0.17, 10] m (a hole is not within tolerance): 10 equal-width bins of "
            "R on [0, 1], sum over bins of (pixels in bin / pixels) x |mean R - share within tolerance|"
        ),
        "pixel_counts": (
            "over pixels with reference depth in [0.17, 10] m: missing = no valid raw depth (0 or "
            "outside [0.17, 10] m); correct = valid with |D - D_ref| <= max(0.01 m, 0.02 D_ref); "
            "wrong = valid otherwise"
        ),
    }
)


def wrong_while_valid(
    depth_m: npt.ArrayLike, ref_m: npt.ArrayLike, tol_m: float = REAL_TOL_M
) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
    """``(wrong, valid)`` bool masks for the real-frame AUPRC.

    ``valid`` = raw and reference depth both in [0.17, 10] m; ``wrong`` = valid and
    |D - D_ref| > ``tol_m``. Holes are not in ``valid``: this label asks whether R ranks the pixels
    that look fine (they carry depth) but are off, which a hole detector cannot answer.
    """
    if not tol_m > 0:
        raise InputError(f"tol_m must be > 0, got {tol_m}")
    _, valid, err = _depth_masks(depth_m, ref_m)
    return valid & (err > tol_m), valid


def within_tolerance(
    depth_m: npt.ArrayLike, ref_m: npt.ArrayLike, tol_m: float = REAL_TOL_M
) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
    """``(within, has_ref)``: the event R is calibrated against, and where it is defined.

    ``has_ref`` = reference depth in [0.17, 10] m; ``within`` = valid raw depth with
    |D - D_ref| <= ``tol_m`` (a hole never is: its depth cannot be used).
    """
    if not tol_m > 0:
        raise InputError(f"tol_m must be > 0, got {tol_m}")
    in_ref, valid, err = _depth_masks(depth_m, ref_m)
    return valid & (err <= tol_m), in_ref


@dataclass(frozen=True)
class PixelCounts:
    """Missing / correct / wrong pixels among those with reference depth; add two to pool frames."""

    missing: int
    correct: int
    wrong: int

    def __add__(self, other: PixelCounts) -> PixelCounts:
        return PixelCounts(
            self.missing + other.missing, self.correct + other.correct, self.wrong + other.wrong
        )

    @property
    def total(self) -> int:
        return self.missing + self.correct + self.wrong


def pixel_counts(
    depth_m: npt.ArrayLike,
    ref_m: npt.ArrayLike,
    abs_tol_m: float = COUNT_ABS_TOL_M,
    rel_tol: float = COUNT_REL_TOL,
) -> PixelCounts:
    """Missing / correct / wrong counts at a tolerance that grows with distance.

    Over pixels with reference depth in [0.17, 10] m: missing = no valid raw depth (0 or outside
    [0.17, 10] m); correct = valid with |D - D_ref| <= max(``abs_tol_m``, ``rel_tol`` x D_ref);
    wrong = the other valid ones. The three add up to the pixels with reference depth. The
    tolerance scales with distance because stereo depth error does (a fixed 2 cm is strict at 4 m
    and loose at 0.4 m).
    """
    if not (abs_tol_m >= 0 and rel_tol >= 0 and abs_tol_m + rel_tol > 0):
        raise InputError(f"tolerances must be >= 0 and not both 0, got {abs_tol_m}, {rel_tol}")
    in_ref, valid, err = _depth_masks(depth_m, ref_m)
    tol = np.maximum(abs_tol_m, rel_tol * np.asarray(ref_m, np.float64))
    correct = valid & (err <= tol)
    return PixelCounts(
        missing=int((in_ref & ~valid).sum()),
        correct=int(correct.sum()),
        wrong=int((valid & ~correct).sum()),
    )


@dataclass(frozen=True)
class Calibration:
    """A reliability diagram: per bin of predicted probability, its count, mean and observed rate.

    ``edges`` has ``bins + 1`` entries; empty bins have count 0 and NaN means. ``ece`` weights each
    bin's |mean predicted - observed| by its share of the pixels.
    """

    edges: tuple[float, ...]
    counts: tuple[int, ...]
    mean_predicted: tuple[float, ...]
    observed: tuple[float, ...]
    ece: float

    def to_dict(self) -> dict[str, object]:
        """JSON-ready (NaN of empty bins as None)."""

        def clean(v: tuple[float, ...]) -> list[float | None]:
            return [None if np.isnan(x) else x for x in v]

        return {
            "ece": self.ece,
            "edges": list(self.edges),
            "counts": list(self.counts),
            "mean_predicted": clean(self.mean_predicted),
            "observed": clean(self.observed),
        }


def calibration(probability: npt.ArrayLike, outcome: npt.ArrayLike, bins: int = ECE_BINS) -> Calibration:
    """Reliability diagram and expected calibration error of ``probability`` for the bool ``outcome``.

    ``probability`` in [0, 1] (e.g. R), ``outcome`` bool of the same size (e.g. depth within
    tolerance). ``bins`` equal-width bins on [0, 1], each closed on the left, the last also on the
    right (p = 1 falls in the last bin). ECE = sum over bins of (n_b / n) |mean p_b - mean outcome_b|.
    """
    if isinstance(bins, bool) or not isinstance(bins, int | np.integer) or bins < 1:
        raise InputError(f"bins must be an integer >= 1, got {bins!r}")
    p, y = _scores_labels(probability, outcome)
    if np.any(p < 0) or np.any(p > 1):
        raise InputError("probability must lie in [0, 1]")
    idx = np.minimum((p * bins).astype(np.int64), bins - 1)
    counts = np.bincount(idx, minlength=bins)
    sum_p = np.bincount(idx, weights=p, minlength=bins)
    sum_y = np.bincount(idx, weights=y.astype(np.float64), minlength=bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_p = np.where(counts > 0, sum_p / counts, np.nan)
        obs = np.where(counts > 0, sum_y / counts, np.nan)
    gaps = np.abs(sum_p - sum_y)  # n_b |mean p_b - mean y_b|, 0 for empty bins
    return Calibration(
        edges=tuple(float(e) for e in np.linspace(0.0, 1.0, bins + 1)),
        counts=tuple(int(c) for c in counts),
        mean_predicted=tuple(float(v) for v in mean_p),
        observed=tuple(float(v) for v in obs),
        ece=float(gaps.sum() / p.size),
    )
