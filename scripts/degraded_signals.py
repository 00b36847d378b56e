"""Exploration tool behind docs/degraded-mode.md: trace candidate trigger signals per step, then scan.

``trace OUT.jsonl SCENE:SEED:GLARE ...`` runs the closed-loop trial of the degraded-mode study (DRM+RGF,
shipped model, 424 x 240, start-goal 4-9 m) with the slow-down policy off and writes one line per trial
with every candidate signal at every 0.2 s step, the robot's clearance to the true geometry and, for
a collision, whether glass was hit. A first argument ``'{"signal": NAME, "alpha": A, "on": X, "off":
Y}'`` turns the policy on and drives it from that signal instead of the engine's trigger (the
prototype of a trigger, before it existed in services/fusion). Signals are computed from the frame,
the reliability map, the pose and the navigation map after the update; ``beyond`` / ``short`` use
the clean depth (analysis only). ``scan L0.jsonl DEG.jsonl --signals A,B --on 0.05,0.1 --hold 0,2``
replays the hysteresis offline on policy-off traces: whether it ever fires at L0, its share of time
on and episodes per trial in each degraded scene, and how many steps before each collision it was
on. ``--json FILE`` writes the scan. Run with ``nice -n 19`` and OPENBLAS_NUM_THREADS=1.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from typing import Any

import numpy as np
from scipy.ndimage import distance_transform_edt

from glareguard.camera import D435_848x480
from glareguard.evaluation.jobs import TrialSpec, _estimator, _Oracle, fusion_settings_for, make_engine
from glareguard.evaluation.perception import SimPerception, scene_fusion_settings
from glareguard.evaluation.scenes import build_scene
from glareguard.navsim.goals import make_start_goals, reference_costmap
from glareguard.navsim.settings import NavSettings, SlowdownSettings
from glareguard.navsim.trial import CostmapView, run_trial
from glareguard.services.fusion.engine import CostmapEngine

NPIX = 424 * 240
CELL = 0.05


def signals(d, r, T, intr, state, origin, res, pose, prob, gt):
    """Every candidate signal of one step (see the module docstring); names: docs/degraded-mode.md."""
    out: dict[str, Any] = {}
    valid = (d >= 0.17) & (d <= 10.0)
    n = d.size
    for tau in (0.3, 0.5, 0.7, 0.9):
        low = r < tau
        out[f"valid_{tau}"] = float((valid & low).sum() / max(valid.sum(), 1))
        out[f"all_{tau}"] = float(((valid & low) | ~valid).sum() / n)
    out["hole"] = float((~valid).sum() / n)
    out["eng_all"] = float((r < 0.3).sum() / n)
    ev = (gt > 0.17) & (gt < 10)
    beyond = valid & ev & (d > 1.1 * gt)
    short = valid & ev & (d < 0.9 * gt)
    out["beyond"] = float(beyond.sum() / n)
    out["beyond_low"] = float((beyond & (r < 0.3)).sum() / max(beyond.sum(), 1))
    out["short"] = float(short.sum() / n)
    out["short_low"] = float((short & (r < 0.3)).sum() / max(short.sum(), 1))
    good = valid & ev & ~beyond & ~short
    out["good_low"] = float((good & (r < 0.3)).sum() / max(good.sum(), 1))
    H, W = d.shape
    u = (np.arange(W) - intr.cx) / intr.fx
    v = (np.arange(H) - intr.cy) / intr.fy
    x = u[None, :] * d
    y = v[:, None] * d
    z = d
    wx = T[0, 0] * x + T[0, 1] * y + T[0, 2] * z + T[0, 3]
    wy = T[1, 0] * x + T[1, 1] * y + T[1, 2] * z + T[1, 3]
    wz = T[2, 0] * x + T[2, 1] * y + T[2, 2] * z + T[2, 3]
    h = np.hypot(wx - T[0, 3], wy - T[1, 3])
    band = valid & (wz >= 0.1) & (wz <= 2.0)
    for D in (1.0, 1.5, 2.5):
        sel = band & (h <= D)
        out[f"nearband_{D}_n"] = int(sel.sum())
        out[f"nearband_{D}_low"] = float(((r < 0.3) & sel).sum() / max(sel.sum(), 1))
        near = valid & (h <= D)
        out[f"near_{D}_low"] = float(((r < 0.3) & near).sum() / max(near.sum(), 1))
    # Obstacle-band endpoints in the path ahead of the camera, gated (R < 0.3) or accepted.
    hx, hy = T[0, 2], T[1, 2]
    nrm = math.hypot(hx, hy)
    hx, hy = hx / nrm, hy / nrm
    ax = (wx - T[0, 3]) * hx + (wy - T[1, 3]) * hy
    lat = -(wx - T[0, 3]) * hy + (wy - T[1, 3]) * hx
    low_r = r < 0.3
    for L in (0.8, 1.2, 1.8):
        for hw in (0.3, 0.5):
            inc = band & (ax >= 0.0) & (ax <= L) & (np.abs(lat) <= hw)
            g = inc & low_r
            a = inc & ~low_r
            gc = np.unique(_cells(wx, wy, g, res))
            ac = np.unique(_cells(wx, wy, a, res))
            only = np.setdiff1d(gc, ac)
            out[f"pg_{L}_{hw}_px"] = int(g.sum())
            out[f"pa_{L}_{hw}_px"] = int(a.sum())
            out[f"pg_{L}_{hw}_cells"] = int(gc.size)
            out[f"pa_{L}_{hw}_cells"] = int(ac.size)
            out[f"pgo_{L}_{hw}_cells"] = int(only.size)
            if hw == 0.3 and L != 0.8:  # the shipped path with the trigger's own R threshold
                for tau in (0.5, 0.7, 0.9):
                    lo = r < tau
                    gt_ = np.unique(_cells(wx, wy, inc & lo, res))
                    at_ = np.unique(_cells(wx, wy, inc & ~lo, res))
                    out[f"pgo_{L}_{hw}_t{tau}_cells"] = int(np.setdiff1d(gt_, at_).size)
    # Pixels whose ray would meet the floor inside the path ahead.
    dwx = T[0, 0] * u[None, :] + T[0, 1] * v[:, None] + T[0, 2]
    dwy = T[1, 0] * u[None, :] + T[1, 1] * v[:, None] + T[1, 2]
    dwz = T[2, 0] * u[None, :] + T[2, 1] * v[:, None] + T[2, 2]
    down = dwz < -1e-6
    tf = np.where(down, -T[2, 3] / np.where(down, dwz, -1.0), np.inf)
    with np.errstate(invalid="ignore"):
        fax = (tf * dwx) * hx + (tf * dwy) * hy
        flat = -(tf * dwx) * hy + (tf * dwy) * hx
    for L in (0.8, 1.2, 1.8):
        fl = down & (fax >= 0.0) & (fax <= L) & (np.abs(flat) <= 0.3)
        nfl = int(fl.sum())
        out[f"fl_{L}_n"] = nfl
        out[f"fl_{L}_hole"] = float((fl & ~valid).sum() / max(nfl, 1))
        out[f"fl_{L}_unv"] = float((fl & valid & low_r).sum() / max(nfl, 1))
        out[f"fl_{L}_obsacc"] = float((fl & valid & ~low_r & (d < 0.9 * tf)).sum() / max(nfl, 1))
        out[f"fl_{L}_obsg"] = float((fl & valid & low_r & (d < 0.9 * tf)).sum() / max(nfl, 1))
    # Map cells in a corridor ahead of the base that the camera sees (floor point inside the image).
    cyaw, syaw = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
    rows, cols = state.shape
    tinv = np.linalg.inv(T)
    for L in (1.0, 1.5, 2.0):
        aa = np.arange(0.2 + res / 2, 0.2 + L, res / 2)
        bb = np.arange(-0.3, 0.3 + 1e-9, res / 2)
        A, B = np.meshgrid(aa, bb)
        ci = np.floor((pose.x_m + A * cyaw - B * syaw - origin[0]) / res).astype(int)
        ri = np.floor((pose.y_m + A * syaw + B * cyaw - origin[1]) / res).astype(int)
        key = np.unique(ri * cols + ci)
        rr, cc = key // cols, key % cols
        ok = (rr >= 0) & (rr < rows) & (cc >= 0) & (cc < cols)
        rr, cc = rr[ok], cc[ok]
        cx = origin[0] + (cc + 0.5) * res
        cy = origin[1] + (rr + 0.5) * res
        pc = tinv[:3, :3] @ np.stack([cx, cy, np.zeros_like(cx)]) + tinv[:3, 3:4]
        zc = pc[2]
        uu = intr.fx * pc[0] / np.maximum(zc, 1e-6) + intr.cx
        vv = intr.fy * pc[1] / np.maximum(zc, 1e-6) + intr.cy
        inview = (zc > 0.1) & (uu >= 0) & (uu < W) & (vv >= 0) & (vv < H)
        st = state[rr, cc]
        nv = int(inview.sum())
        out[f"cor_{L}_unk"] = float(((st == -1) & inview).sum() / max(nv, 1))
        out[f"cor_{L}_occ"] = float(((st == 1) & inview).sum() / max(nv, 1))
        out[f"cor_{L}_susp"] = float(((prob[rr, cc] > 0.55) & (st != 1) & inview).sum() / max(nv, 1))
    return out


def _cells(wx: Any, wy: Any, sel: Any, res: float) -> Any:
    """One integer key per world cell of the selected points."""
    return np.floor(wy[sel] / res).astype(np.int64) * 100003 + np.floor(wx[sel] / res).astype(np.int64)


def sig(s: dict[str, Any], name: str) -> float:
    """A named signal from a traced step (derived names: pgor_L_HW, pgort_L_HW_T, nearfrac_D, flu_L)."""
    if name.startswith("pgort_"):  # the path trigger counting R below its own threshold t
        _, L, hw, t = name.split("_")
        return s[f"pgo_{L}_{hw}_t{t}_cells"] / (round(float(L) / CELL) * round(2 * float(hw) / CELL))
    if name.startswith("pgor_"):  # the path trigger: gated-only path cells / path cells
        _, L, hw = name.split("_")
        return s[f"pgo_{L}_{hw}_cells"] / (round(float(L) / CELL) * round(2 * float(hw) / CELL))
    if name.startswith("nearfrac_"):  # low-R obstacle-band pixels within D m, as a share of the image
        D = name.split("_")[1]
        return s[f"nearband_{D}_low"] * s[f"nearband_{D}_n"] / NPIX
    if name.startswith("flu_"):  # floor rays of the path that are holes or low R
        L = name.split("_")[1]
        return s[f"fl_{L}_hole"] + s[f"fl_{L}_unv"]
    return float(s[name])


class Trigger:
    """EMA over the 6 camera frames of a step, on / off thresholds, optional release in steps."""

    def __init__(self, cfg: dict[str, Any]) -> None:
        self.cfg = cfg
        self.sm: float | None = None
        self.on = False
        self.below = 0

    def step(self, value: float) -> bool:
        c = self.cfg
        if c["signal"] == "always":
            return True
        for _ in range(6):
            self.sm = value if self.sm is None else c["alpha"] * value + (1 - c["alpha"]) * self.sm
            if self.on:
                self.below = self.below + 1 if self.sm < c["off"] else 0
                self.on = self.below <= c.get("release_frames", 0)
            else:
                self.on = self.sm >= c["on"]
                self.below = 0
        return self.on


def trace(spec: TrialSpec, trig_cfg: dict[str, Any] | None) -> dict[str, Any]:
    """One trial with every step's signals (a copy of jobs.run_spec's set-up, with taps)."""
    t0 = time.perf_counter()
    nav = NavSettings(slowdown=SlowdownSettings(enabled=trig_cfg is not None))
    trig = Trigger(trig_cfg) if trig_cfg else None
    scene, profile = build_scene(spec.scene, spec.scene_seed, spec.glare)
    intr = D435_848x480.scaled(spec.width, spec.height)
    sg = make_start_goals(scene, 1, spec.scene_seed, nav, spec.min_distance_m, spec.max_distance_m)[0]
    ref_costs, ref_frame = reference_costmap(scene, nav)
    run_trial(
        scene.collides,
        sg.start,
        sg.goal_xy_m,
        _Oracle(CostmapView(ref_costs, ref_frame)),
        nav,
        sg.optimal_length_m,
    )
    fs, centre = scene_fusion_settings(fusion_settings_for(spec, nav), scene)
    engine, map_engine = make_engine(spec, fs, intr), make_engine(spec, fs, intr)
    oracle = CostmapEngine(fs, intr, "validity_gating")
    est = _estimator(spec.model)
    sim_seed = 1000 * spec.scene_seed + sum(map(ord, spec.scene))
    per = SimPerception(
        scene, spec.glare, engine, oracle, centre, intr, est, sim_seed, profile=profile,
        map_engine=map_engine, frames_per_step=nav.camera_frames_per_step,
    )  # fmt: skip
    cap: dict[str, Any] = {}
    render = per.sim.render

    def tapped_render(T):
        cap["f"], cap["T"] = render(T), T
        return cap["f"]

    per.sim.render = tapped_render  # type: ignore[method-assign]
    predict = est.predict

    class Tap:
        def predict(self, rgb, d, prev=None):
            cap["r"] = predict(rgb, d, prev)
            return cap["r"]

    per.estimator = Tap()
    steps: list[dict[str, Any]] = []

    class Traced:
        def observe(self, pose):
            view = per.observe(pose)
            snap = per.last
            f = cap["f"]
            s = signals(
                f.depth_m, cap["r"], cap["T"], intr, snap.state, snap.origin_xy_m, snap.resolution_m, pose,
                snap.occupancy_prob, f.depth_gt_m,
            )  # fmt: skip
            s.update(x=pose.x_m, y=pose.y_m, yaw=pose.yaw_rad, eng_ratio=snap.low_reliability_ratio)
            if trig is not None:
                s["trig"] = trig.step(sig(s, trig.cfg["signal"]) if trig.cfg["signal"] != "always" else 1.0)
                view = CostmapView(view.costs, view.frame, s["trig"])
            steps.append(s)
            return view

        def clear_costmap(self) -> None:
            per.clear_costmap()

    res = run_trial(scene.collides, sg.start, sg.goal_xy_m, Traced(), nav, sg.optimal_length_m)
    occ, oorig = scene.reference_occupancy(CELL)
    dist = distance_transform_edt(~occ) * CELL
    for s in steps:
        c = int((s["x"] - oorig[0]) / CELL)
        ri = int((s["y"] - oorig[1]) / CELL)
        s["clear_m"] = float(dist[min(max(ri, 0), dist.shape[0] - 1), min(max(c, 0), dist.shape[1] - 1)])
    hit = None
    if res.outcome == "collision":
        x, y, _ = res.trajectory[-1]
        g = scene.glass
        dx = np.maximum(np.maximum(g[:, 0] - x, x - g[:, 3]), 0.0) if len(g) else np.array([9.0])
        dy = np.maximum(np.maximum(g[:, 1] - y, y - g[:, 4]), 0.0) if len(g) else np.array([9.0])
        hit = "glass" if np.any(dx * dx + dy * dy < 0.2**2) else "other"
    return {
        "key": spec.key, "scene": spec.scene, "seed": spec.scene_seed, "glare": spec.glare,
        "outcome": res.outcome, "hit": hit, "time_s": res.time_s, "optimal_m": sg.optimal_length_m,
        "limit_s": nav.time_limit_s(sg.optimal_length_m), "stops": res.stops, "clears": res.clears,
        "wall_s": time.perf_counter() - t0, "degraded_time_s": res.degraded_time_s,
        "pause_time_s": res.pause_time_s, "trigger": trig_cfg, "trace": steps,
    }  # fmt: skip


def ema(values: list[float], alpha: float, k: int = 6) -> list[float]:
    """The engine's EMA, applied k times per step (the step's frame is fused k times)."""
    out, sm = [], None
    for v in values:
        for _ in range(k):
            sm = v if sm is None else alpha * v + (1 - alpha) * sm
        out.append(float(sm))  # type: ignore[arg-type]
    return out


def hysteresis(values: list[float], on: float, off: float, hold_steps: int) -> list[bool]:
    """On at >= on; off after more than ``hold_steps`` steps below off (per step, after the EMA)."""
    st, below, out = False, 0, []
    for v in values:
        if st:
            below = below + 1 if v < off else 0
            if below > hold_steps:
                st, below = False, 0
        elif v >= on:
            st, below = True, 0
        out.append(st)
    return out


def scan(
    l0: list[dict[str, Any]],
    dg: list[dict[str, Any]],
    names: list[str],
    ons: list[float],
    holds: list[float],
    alpha: float,
) -> list[dict[str, Any]]:
    rows = []
    for name in names:
        for on in ons:
            for hold_s in holds:
                off, hs = 0.7 * on, round(hold_s / 0.2)
                fired = [
                    r["key"]
                    for r in l0
                    if any(hysteresis(ema([sig(s, name) for s in r["trace"]], alpha), on, off, hs))
                ]
                row: dict[str, Any] = {"signal": name, "alpha": alpha, "on": on, "off": off, "hold_s": hold_s}
                row["l0_trials_fired"] = len(fired)
                row["l0_trials"] = len(l0)
                l0_vals = [max(ema([sig(s, name) for s in r["trace"]], alpha)) for r in l0]
                row["l0_max_smoothed"] = max(l0_vals) if l0_vals else None
                lead = {}
                for sc in sorted({r["scene"] for r in dg}):
                    rs = [r for r in dg if r["scene"] == sc]
                    tot = on_steps = episodes = 0
                    for r in rs:
                        h = hysteresis(ema([sig(s, name) for s in r["trace"]], alpha), on, off, hs)
                        tot += len(h)
                        on_steps += sum(h)
                        episodes += sum(1 for a, b in zip([False, *h], h, strict=False) if b and not a)
                        if r["outcome"] == "collision":
                            first = [i for i, x in enumerate(h) if x and i >= len(h) - 15]
                            lead[f"{sc}:{r['seed']}:{r['hit']}"] = (len(h) - first[0]) if first else None
                    row[f"{sc}_on_pct"] = 100.0 * on_steps / max(tot, 1)
                    row[f"{sc}_episodes_per_trial"] = episodes / max(len(rs), 1)
                row["steps_on_before_collision"] = lead
                rows.append(row)
    return rows


def stats(
    l0: list[dict[str, Any]], dg: list[dict[str, Any]], names: list[str], alpha: float
) -> dict[str, Any]:
    """Per signal (EMA-smoothed as the engine does): L0 max / p99 / p50, per degraded scene p50 / p90,
    and each collision's largest value in its last 10 steps (2 s)."""
    out: dict[str, Any] = {}
    for name in names:
        sm = {r["key"]: ema([sig(s, name) for s in r["trace"]], alpha) for r in l0 + dg}
        l0v = np.concatenate([sm[r["key"]] for r in l0])
        row: dict[str, Any] = {
            "l0_max": float(l0v.max()),
            "l0_p99": float(np.percentile(l0v, 99)),
            "l0_p50": float(np.median(l0v)),
        }
        for sc in sorted({r["scene"] for r in dg}):
            v = np.concatenate([sm[r["key"]] for r in dg if r["scene"] == sc])
            row[f"{sc}_p50"] = float(np.median(v))
            row[f"{sc}_p90"] = float(np.percentile(v, 90))
        row["collisions_last_2s_max"] = {
            f"{r['scene']}:{r['seed']}:{r['hit']}": max(sm[r["key"]][-10:])
            for r in dg
            if r["outcome"] == "collision"
        }
        out[name] = row
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("trace")
    t.add_argument("out")
    t.add_argument("items", nargs="+", help="optional trigger JSON, then scene:seed:glare ...")
    s = sub.add_parser("scan")
    s.add_argument("l0")
    s.add_argument("deg")
    s.add_argument("--signals", required=True)
    s.add_argument("--on", required=True)
    s.add_argument("--hold", default="0")
    s.add_argument("--alpha", type=float, default=0.2)
    s.add_argument("--json")
    st = sub.add_parser("stats")
    st.add_argument("l0")
    st.add_argument("deg")
    st.add_argument("--signals", required=True)
    st.add_argument("--alpha", type=float, default=0.2)
    st.add_argument("--json")
    a = ap.parse_args()
    if a.cmd == "trace":
        items = list(a.items)
        cfg = json.loads(items.pop(0)) if items[0].startswith("{") else None
        with open(a.out, "a", encoding="utf-8") as fh:
            for item in items:
                sc, sd, gl = item.split(":")
                spec = TrialSpec(
                    glare=gl,
                    method="drm_rgf",
                    scene=sc,
                    scene_seed=int(sd),
                    width=424,
                    height=240,
                    slowdown=cfg is not None,
                )
                rec = trace(spec, cfg)
                print(
                    sc,
                    sd,
                    gl,
                    rec["outcome"],
                    rec["hit"],
                    round(rec["time_s"], 1),
                    round(rec["wall_s"], 1),
                    flush=True,
                )
                fh.write(json.dumps(rec) + "\n")
                fh.flush()
        return 0

    def load(path: str) -> list[dict[str, Any]]:
        with open(path, encoding="utf-8") as fh:
            return [json.loads(line) for line in fh if line.strip()]

    if a.cmd == "stats":
        res = stats(load(a.l0), load(a.deg), a.signals.split(","), a.alpha)
        for name, row in res.items():
            print(name, {k: (round(v, 4) if isinstance(v, float) else v) for k, v in row.items()})
        if a.json:
            with open(a.json, "w", encoding="utf-8") as fh:
                json.dump({"command": " ".join(sys.argv), "signals": res}, fh, indent=1)
        return 0
    rows = scan(load(a.l0), load(a.deg), a.signals.split(","), [float(x) for x in a.on.split(",")],
                [float(x) for x in a.hold.split(",")], a.alpha)  # fmt: skip
    for r in rows:
        sc = " ".join(f"{k[:-7]}={r[k]:.1f}%" for k in r if k.endswith("_on_pct"))
        print(
            f"{r['signal']} on={r['on']:.3f} hold={r['hold_s']}s L0 fired {r['l0_trials_fired']}/{r['l0_trials']} | {sc} | lead {r['steps_on_before_collision']}"
        )
    if a.json:
        with open(a.json, "w", encoding="utf-8") as fh:
            json.dump({"command": " ".join(sys.argv), "rows": rows}, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
