"""Pictures of simulated frames for the docs: RGB, measured depth, and its error against the truth."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from glareguard import metrics
from glareguard.extras import require
from glareguard.sim.sequence import simulate_sequence
from glareguard.sim.simulator import SimFrame


def frame_at(scene: str, glare: str, index: int, seed: int) -> SimFrame:
    """Frame ``index`` of the sequence (scene, glare, seed)."""
    last = None
    for _, f in simulate_sequence(scene, glare, index + 1, seed=seed):
        last = f
    assert last is not None
    return last


def save_panel(frames: dict[str, SimFrame], out: Path, title: str) -> None:
    """One row per entry: RGB | measured depth (holes black) | |D - D*| (holes grey)."""
    require("plots", what="the simulator figures")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(frames)
    fig, axes = plt.subplots(n, 3, figsize=(13.5, 2.75 * n + 0.4), squeeze=False)
    for row, (label, f) in enumerate(frames.items()):
        s = metrics.depth_corruption_stats(f.depth_m, f.depth_gt_m)
        ax = axes[row]
        ax[0].imshow(f.rgb)
        ax[0].set_title(f"{label}: RGB", fontsize=9)
        d = np.ma.masked_where(f.depth_m <= 0, f.depth_m)
        cmap = matplotlib.colormaps["turbo"].copy()
        cmap.set_bad("black")
        im = ax[1].imshow(d, cmap=cmap, vmin=0.0, vmax=8.0)
        ax[1].set_title(f"measured depth (m), holes black: {100 * s.hole_rate:.1f} %", fontsize=9)
        fig.colorbar(im, ax=ax[1], fraction=0.03, pad=0.01)
        err = np.abs(f.depth_m - f.depth_gt_m)
        e = np.ma.masked_where((f.depth_m <= 0) | (f.depth_gt_m <= 0), err)
        cmap2 = matplotlib.colormaps["magma"].copy()
        cmap2.set_bad((0.55, 0.55, 0.55))
        im2 = ax[2].imshow(e, cmap=cmap2, vmin=0.0, vmax=1.0)
        ax[2].set_title(
            f"|D - D*| (m), holes grey: spikes {100 * s.spike_rate:.1f} %, RMSE {s.rmse_m:.2f} m", fontsize=9
        )
        fig.colorbar(im2, ax=ax[2], fraction=0.03, pad=0.01)
        for a in ax:
            a.set_xticks([])
            a.set_yticks([])
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=80)
    plt.close(fig)
    _quantize(out)


def _quantize(path: Path) -> None:
    """Palette PNG (256 colours) keeps each picture well under 300 KB."""
    from PIL import Image

    with Image.open(path) as im:
        q = im.convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT)
    q.save(path, optimize=True)


def write_doc_figures(out_dir: Path, seed: int = 2, index: int = 40) -> list[Path]:
    """docs/img/sim_L0.png and sim_L2.png (the three scenes at one level each), and sim_levels.png."""
    paths = []
    for level in ("L0", "L2"):
        frames = {f"{sc} {level}": frame_at(sc, level, index, seed) for sc in ("corridor", "glass", "window")}
        p = out_dir / f"sim_{level}.png"
        save_panel(frames, p, f"Simulated D435 frames at glare {level} (seed {seed}, frame {index})")
        paths.append(p)
    frames = {f"corridor {lv}": frame_at("corridor", lv, index, seed) for lv in ("L0", "L1", "L2")}
    p = out_dir / "sim_levels.png"
    save_panel(frames, p, f"One corridor view at L0 / L1 / L2 (seed {seed}, frame {index})")
    paths.append(p)
    return paths
