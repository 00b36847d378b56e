"""Figures: Fig. 3-style bars per glare level (ours beside the paper's), Fig. 4-style trajectories on costmaps."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from glareguard.evaluation import paper
from glareguard.evaluation.plan import TABLE_V_METHODS
from glareguard.extras import require


def fig3(table_v: dict[str, dict[str, Any]], path: Path) -> None:
    """2 x 4 bars: FOR, FSR, stops/10 m, success per level and method; top row ours, bottom row the paper."""
    require("plots", what="the evaluation figures")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    levels = [lv for lv in ("L0", "L1", "L2") if lv in table_v]
    cols = (
        ("FOR", 0, "FOR ↓"),
        ("FSR", 1, "FSR ↑"),
        ("stops_per_10m", 2, "Emerg. stops / 10 m ↓"),
        ("success", 3, "Success (%) ↑"),
    )
    fig, axes = plt.subplots(2, 4, figsize=(16, 7), constrained_layout=True)
    width = 0.8 / len(TABLE_V_METHODS)
    x = np.arange(len(levels))
    colors = plt.get_cmap("tab10")
    for row, source in enumerate(("ours (simulator, closed loop)", "paper (Table V)")):
        for c, (key, pidx, title) in enumerate(cols):
            ax = axes[row, c]
            for k, m in enumerate(TABLE_V_METHODS):
                if row == 0:
                    vals = [table_v[lv][m][key] for lv in levels]
                else:
                    vals = [paper.TABLE_V[lv][m][pidx] for lv in levels]
                ax.bar(x + (k - 2) * width, vals, width, label=paper.METHOD_LABELS[m], color=colors(k))
            ax.set_xticks(x, levels)
            ax.set_title(f"{title} — {source}", fontsize=9)
            if key in ("FOR", "FSR"):
                ax.set_ylim(0, 1.05)
            if key == "success":
                ax.set_ylim(0, 105)
    axes[0, 0].legend(fontsize=7, loc="upper left")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig4(base: dict[str, Any], drm: dict[str, Any], path: Path) -> None:
    """Final occupancy state of each method with the driven and the ideal trajectory, same start-goal pair."""
    trajectory_panels(
        [("Baseline TSDF", base), ("DRM+RGF", drm)],
        path,
        f"L2 glare, scene {base['scene']} seed {base['scene_seed']}: occupancy (red) after the trial; "
        "black = true geometry",
    )


def _num(value: float | None, digits: int) -> str:
    return "n/a" if value is None else f"{value:.{digits}f}"


def trajectory_panels(
    panels: Sequence[tuple[str, dict[str, Any]]],
    path: Path,
    title: str,
    glass_boxes: npt.NDArray[np.float64] | None = None,
) -> None:
    """One panel per (label, trial record kept with ``keep_maps``): the final occupancy state, the true
    geometry, the driven and the ideal-sensor trajectory and the goal, all cropped alike.

    ``glass_boxes`` (n, 6) world boxes (x0, y0, z0, x1, y1, z1) are outlined in cyan (the scene's panes).
    Panels stack in one column when the crop is wide (corridors), else they sit side by side, two per row.
    """
    require("plots", what="the evaluation figures")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Rectangle

    if not panels:
        raise ValueError("trajectory_panels needs at least one panel")
    recs = [rec for _, rec in panels]
    pts = np.concatenate([np.asarray(r[k]) for r in recs for k in ("trajectory", "ideal_trajectory")])
    x0, y0 = pts.min(axis=0) - 1.5
    x1, y1 = pts.max(axis=0) + 1.5
    wide = (x1 - x0) > 1.6 * (y1 - y0)
    n = len(panels)
    nrows, ncols = (n, 1) if wide else ((n + 1) // 2, min(n, 2))
    size = (12, 3.5 * n) if wide else (7 * ncols, 6 * nrows)
    fig, axes = plt.subplots(nrows, ncols, figsize=size, constrained_layout=True, squeeze=False)
    cmap = ListedColormap(["#d9d9d9", "#ffffff", "#d62728"])  # unknown, free, occupied
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    for ax, (label, rec) in zip(axes.ravel(), panels, strict=False):
        state = np.asarray(rec["map_state"], np.int8)
        ref = np.asarray(rec["map_reference"], bool)
        res = float(rec["resolution_m"])
        ox, oy = rec["map_origin"]
        extent = (ox, ox + state.shape[1] * res, oy, oy + state.shape[0] * res)
        ax.imshow(
            state + 1, origin="lower", extent=extent, cmap=cmap, vmin=0, vmax=2, interpolation="nearest"
        )
        ax.contour(
            np.linspace(extent[0], extent[1], ref.shape[1]),
            np.linspace(extent[2], extent[3], ref.shape[0]),
            ref.astype(float),
            levels=[0.5],
            colors="k",
            linewidths=0.6,
        )
        for b in [] if glass_boxes is None else np.asarray(glass_boxes, np.float64):
            ax.add_patch(Rectangle((b[0], b[1]), b[3] - b[0], b[4] - b[1], fill=False, ec="#17becf", lw=1.6))
        ideal = np.asarray(rec["ideal_trajectory"])
        traj = np.asarray(rec["trajectory"])
        ax.plot(ideal[:, 0], ideal[:, 1], "--", color="#2ca02c", lw=1.2, label="ideal-sensor path")
        ax.plot(traj[:, 0], traj[:, 1], "-", color="#1f77b4", lw=2.0, label="driven")
        ax.plot(traj[0, 0], traj[0, 1], "o", color="#1f77b4")
        ax.plot(*rec["goal"], "*", color="#ff7f0e", ms=14, label="goal")
        ax.set_title(
            f"{label}: {rec['outcome']}, {rec['distance_m']:.1f} m driven, {rec['stops']} stops, "
            f"FOR {_num(rec.get('FOR'), 3)}, recall {_num(rec.get('obstacle_recall'), 2)}",
            fontsize=9,
        )
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.legend(fontsize=7, loc="upper right")
    fig.suptitle(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)
