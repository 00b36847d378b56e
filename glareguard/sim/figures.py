"""Pictures of simulated frames for the docs: RGB, measured depth, and its error against the truth."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt

from glareguard import metrics
from glareguard.camera import D435_848x480, Intrinsics, backproject, camera_to_world
from glareguard.extras import require
from glareguard.sim.corruption import ARTIFACT_NAMES
from glareguard.sim.scene import Scene
from glareguard.sim.scenes import make_scene
from glareguard.sim.sequence import simulate_sequence
from glareguard.sim.simulator import SimFrame, Simulator

EVAL_STREAM = D435_848x480.scaled(424, 240)  # the closed-loop evaluation's stream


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
    """docs/img/sim_L0.png and sim_L2.png (the three scenes at one level each), sim_levels.png and
    sim_glass_mirror.png."""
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
    paths.append(save_glass_mirror_figure(out_dir / "sim_glass_mirror.png"))
    paths.append(save_tabletop_figure(out_dir / "sim_tabletop.png"))
    return paths


def save_tabletop_figure(out: Path, seeds: tuple[int, ...] = (500, 503, 506), index: int = 20) -> Path:
    """Table-top training scenes: RGB | measured depth (holes black) | |D - D*| up to 5 cm (holes grey)."""
    require("plots", what="the simulator figures")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from glareguard.sim.simulator import Simulator
    from glareguard.sim.tabletop import TABLETOP_INTRINSICS, make_tabletop_scene, tabletop_poses

    fig, axes = plt.subplots(len(seeds), 3, figsize=(13.5, 2.75 * len(seeds) + 0.4), squeeze=False)
    for row, seed in enumerate(seeds):
        level = ("L0", "L1")[row % 2]
        scene = make_tabletop_scene(seed)
        sim = Simulator(scene, level, intrinsics=TABLETOP_INTRINSICS, seed=seed)
        poses = tabletop_poses(scene, index + 1, seed)
        for i in range(index + 1):
            f = sim.render(poses[i])
        ax = axes[row]
        ax[0].imshow(f.rgb)
        ax[0].set_title(f"table-top seed {seed} {level}: RGB", fontsize=9)
        cmap = matplotlib.colormaps["turbo"].copy()
        cmap.set_bad("black")
        im = ax[1].imshow(np.ma.masked_where(f.depth_m <= 0, f.depth_m), cmap=cmap, vmin=0.3, vmax=1.2)
        ax[1].set_title("measured depth (m), holes black", fontsize=9)
        fig.colorbar(im, ax=ax[1], fraction=0.03, pad=0.01)
        bad = (f.depth_m <= 0) | (f.depth_gt_m <= 0)
        cmap2 = matplotlib.colormaps["magma"].copy()
        cmap2.set_bad((0.55, 0.55, 0.55))
        e = np.ma.masked_where(bad, np.abs(f.depth_m - f.depth_gt_m))
        im2 = ax[2].imshow(e, cmap=cmap2, vmin=0.0, vmax=0.05)
        ax[2].set_title("|D - D*| (m, clipped at 0.05), holes grey", fontsize=9)
        fig.colorbar(im2, ax=ax[2], fraction=0.03, pad=0.01)
        for a in ax:
            a.set_xticks([])
            a.set_yticks([])
    fig.suptitle(f"Table-top training scenes with glass bottles (frame {index})", fontsize=10)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=80)
    plt.close(fig)
    _quantize(out)
    return out


def _world_points(
    f: SimFrame, intrinsics: Intrinsics, mask: npt.NDArray[np.bool_]
) -> npt.NDArray[np.float64]:
    """World points (n, 3) of the measured depth at the pixels in ``mask``."""
    return camera_to_world(backproject(f.depth_m, intrinsics, mask), f.T_world_camera).T


def glass_mirror_views(
    seed: int = 3, glare: str = "L2", offsets_m: tuple[float, ...] = (-1.0, 0.0, 1.0)
) -> tuple[Scene, dict[float, SimFrame]]:
    """Frames of the glass lobby from robot positions 2.5 m before the partition, facing it, offset
    sideways by ``offsets_m`` (each view its own sequence's first frame, so the image-anchored artifacts
    start alike and only the viewpoint differs)."""
    sc = make_scene("glass", seed)
    sim = Simulator(sc, glare, intrinsics=EVAL_STREAM, seed=seed)
    x0, y0 = sc.start_xy_m
    frames: dict[float, SimFrame] = {}
    for dx in offsets_m:
        sim.reset()
        frames[dx] = sim.render(sim.camera_pose(x0 + dx, y0, np.pi / 2))
    return sc, frames


def save_glass_mirror_figure(out: Path, seed: int = 3) -> Path:
    """docs/img/sim_glass_mirror.png: which glass mode decided each pane pixel in one view, and in plan
    view where the mirror patches' points land from three viewpoints (behind the pane, on the mirror
    images of the objects in front of it)."""
    require("plots", what="the simulator figures")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Circle, Rectangle

    sc, frames = glass_mirror_views(seed)
    modes = ("glass_see_through", "glass_reflection", "glass_hole", "glass_mirror")
    colours = ("tab:cyan", "tab:orange", "black", "magenta")
    fig, (ax0, ax1, ax2) = plt.subplots(1, 3, figsize=(15.0, 4.2))
    mid = frames[sorted(frames)[len(frames) // 2]]
    ax0.imshow(mid.rgb)
    ax0.set_title("RGB (middle view)", fontsize=9)
    lab = np.full(mid.artifact_code.shape, np.nan)
    for k, name in enumerate(modes):
        lab[mid.artifact_code == ARTIFACT_NAMES.index(name)] = k
    ax1.imshow(mid.rgb.mean(axis=2), cmap="gray", vmin=0, vmax=255)
    ax1.imshow(
        lab, cmap=ListedColormap(list(colours)), vmin=-0.5, vmax=len(modes) - 0.5, interpolation="nearest"
    )
    ax1.set_title(
        "glass modes: " + ", ".join(f"{m[6:]} ({c})" for m, c in zip(modes, colours, strict=True)), fontsize=8
    )
    for a in (ax0, ax1):
        a.set_xticks([])
        a.set_yticks([])
    for b in sc.boxes:
        ax2.add_patch(Rectangle((b[0], b[1]), b[3] - b[0], b[4] - b[1], color="0.6"))
    for c in sc.cylinders:
        ax2.add_patch(Circle((c[0], c[1]), c[2], color="0.6"))
    for g in sc.glass:
        ax2.plot([g[0], g[3]], [0.5 * (g[1] + g[4])] * 2, color="tab:blue", lw=2)
    code = ARTIFACT_NAMES.index("glass_mirror")
    for (dx, f), col in zip(sorted(frames.items()), ("tab:red", "tab:green", "tab:purple"), strict=False):
        # measured at or beyond the pane: the mirror images themselves (an L2 mismatch offset on top
        # can pull a mirror pixel in front of the pane; those are the spikes' doing)
        p = _world_points(f, EVAL_STREAM, (f.artifact_code == code) & (f.depth_m >= f.depth_gt_m))
        band = (p[:, 2] > 0.1) & (p[:, 2] < 2.0)
        ax2.scatter(
            p[band, 0], p[band, 1], s=1, color=col, label=f"view {dx:+.1f} m: {band.sum()} px in the band"
        )
        t = f.T_world_camera[:3, 3]
        ax2.plot(t[0], t[1], marker="^", color=col)
    x0, x1, y0, y1 = sc.bounds_xy_m[0], sc.bounds_xy_m[2], sc.bounds_xy_m[1], sc.bounds_xy_m[3]
    ax2.set_xlim(x0, x1)
    ax2.set_ylim(y0, y1)
    ax2.set_aspect("equal")
    ax2.legend(fontsize=7, loc="lower right")
    ax2.set_title("plan: mirror points beyond the pane, 0.1-2 m high", fontsize=9)
    fig.suptitle(f"Glass lobby at L2, seed {seed}: mirror patches fixed on the pane", fontsize=10)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=80)
    plt.close(fig)
    return out  # not palette-quantised: it merges the three views' colours into one grey
