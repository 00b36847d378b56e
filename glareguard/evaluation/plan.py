"""Which trials each table needs, per profile. Specs shared by several tables run once.

Setting names: Table V ``(level, method)``; Table VI the paper's three RGF modes plus named variants;
Table VII (lambda, tau_R) pairs; Table VIII (scene, method) at L2; Table IV ablation models; the
degraded-mode table (scene variant, slow-down on/off) for DRM+RGF at L2.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

from glareguard.evaluation.jobs import ORACLE_MODEL, RELIABILITY_METHODS, TrialSpec
from glareguard.evaluation.profiles import EvalProfile
from glareguard.evaluation.scenes import DEGRADED_SCENES
from glareguard.services.fusion.engine import METHODS
from glareguard.sim import GLARE_LEVELS, SCENES

# Table V row order, as in the paper.
TABLE_V_METHODS: tuple[str, ...] = (
    "baseline_tsdf",
    "validity_gating",
    "spatial_median",
    "temporal_rejection",
    "drm_rgf",
)
assert set(TABLE_V_METHODS) == set(METHODS)
# Rows Table V adds after the paper's five: DRM+RGF with our named update rule (services/fusion/rules.py).
TABLE_V_EXTRA: tuple[str, ...] = ("drm_rgf:rate",)
# Table VI: (label, method, overrides). Baseline and weighted+gate are shared with Table V.
TABLE_VI_ROWS: tuple[tuple[str, str, tuple[str, ...]], ...] = (
    ("Baseline TSDF", "baseline_tsdf", ()),
    ("Weighted-only", "drm_rgf", ("rgf.mode=weighted_only",)),
    ("Gate-only", "drm_rgf", ("rgf.mode=gate_only",)),
    ("Weighted+Gate (paper, Eq. 3-4)", "drm_rgf", ()),
    ("Variant: reliability as rate", "drm_rgf:rate", ()),
    # services/fusion/panes.py: unreliable runs between two reliable obstacle edges fused as the pane
    ("Variant: rate + pane completion", "drm_rgf:rate", ("panes.enabled=true",)),
)
# Upper bounds: the same rules fed the soft target of Eq. 1 computed from the clean depth.
TABLE_VI_ORACLE_ROWS: tuple[tuple[str, str], ...] = (
    ("Weighted+Gate, oracle reliability (Eq. 1 from clean depth)", "drm_rgf"),
    ("Variant: rate, oracle reliability", "drm_rgf:rate"),
)
TABLE_VII_ROWS: tuple[tuple[float, float], ...] = (
    (0.75, 0.3),
    (0.95, 0.3),
    (0.85, 0.2),
    (0.85, 0.4),
    (0.85, 0.3),
)
TABLE_VIII_METHODS: tuple[str, ...] = ("baseline_tsdf", "drm_rgf")
# Table IV: the ablation models looked for in the ablation folder (accepted file stems -> row label).
TABLE_IV_MODELS: tuple[tuple[tuple[str, ...], str], ...] = (
    (("drm_net_binary", "binary", "binary_target"), "Binary target + Δdepth + multi-view ref."),
    (("drm_net_rgbd", "rgbd", "rgbd_only", "no_delta"), "Soft target + RGB-D only + multi-view ref."),
    (
        ("drm_net_temporal_ref", "temporal_ref", "temporal"),
        "Soft target + Δdepth + temporal-filter ref. only",
    ),
)


def _table_vii_rows(model_tau_r: float | None) -> tuple[tuple[float, float], ...]:
    rows = TABLE_VII_ROWS
    if model_tau_r is not None:
        tau = round(float(model_tau_r), 3)
        if all(abs(tau - t) > 1e-3 for _, t in rows):
            rows = (*rows[:-1], (0.85, tau), rows[-1])
    return rows


def trial_scene(i: int) -> tuple[str, int]:
    """(scene category, scene seed) of trial i of a setting: categories cycle, seeds advance."""
    return SCENES[i % len(SCENES)], i // len(SCENES)


@dataclass(frozen=True)
class EvalPlan:
    """Specs per table; ``all_specs`` deduplicated in a stable order."""

    table_v: dict[tuple[str, str], list[TrialSpec]]
    table_vi: dict[str, list[TrialSpec]]
    table_vii: dict[tuple[float, float], list[TrialSpec]]
    table_viii: dict[tuple[str, str], list[TrialSpec]]
    table_iv: dict[str, list[TrialSpec]]
    degraded: dict[tuple[str, bool], list[TrialSpec]]
    degraded_oracle: dict[tuple[str, bool], list[TrialSpec]]
    table_v_open: dict[tuple[str, str], list[TrialSpec]] = field(default_factory=dict)

    def trigger_check_specs(self) -> dict[str, list[TrialSpec]]:
        """Method -> Table V's clean L0 DRM+RGF trials: the report's check that the degraded-mode trigger
        stays off on clean drives reads their ``trigger_time_s``, so a resume must have measured it with
        the trigger they resolve to now."""
        return {
            m: specs
            for (lv, m), specs in self.table_v.items()
            if lv == "L0" and m.partition(":")[0] in RELIABILITY_METHODS
        }

    def all_specs(self) -> list[TrialSpec]:
        """Deduplicated specs: Table V first, then the other tables; within each block interleaved by
        trial index across settings (trial 0 of every setting, then trial 1, ...), so a run cut short by
        a deadline leaves every setting of a block with about the same number of trials."""
        seen: dict[str, TrialSpec] = {}
        groups: list[dict[object, list[TrialSpec]]] = [
            self.table_v,  # type: ignore[list-item]
            self.table_vi,  # type: ignore[list-item]
            self.table_vii,  # type: ignore[list-item]
            self.table_viii,  # type: ignore[list-item]
            self.table_iv,  # type: ignore[list-item]
            self.degraded,  # type: ignore[list-item]
            self.degraded_oracle,  # type: ignore[list-item]
            self.table_v_open,  # type: ignore[list-item]
        ]
        for block in (groups[:1], groups[1:]):
            longest = max((len(v) for g in block for v in g.values()), default=0)
            for i in range(longest):
                for g in block:
                    for specs in g.values():
                        if i >= len(specs):
                            continue
                        s = specs[i]
                        if s.key not in seen or (s.keep_maps and not seen[s.key].keep_maps):
                            seen[s.key] = s
        return list(seen.values())


def build_plan(
    profile: EvalProfile, model: str | None, models_dir: Path | None = None, model_tau_r: float | None = None
) -> EvalPlan:
    """All specs of ``profile``; ``model`` is the DRM-Net ONNX path (None = shipped); Table IV's ablation
    models are looked for in ``models_dir`` (see ``TABLE_IV_MODELS``).

    The RGF gate is the paper's fixed tau_R = 0.3 everywhere; ``model_tau_r`` (the model's own
    validation-chosen tau_R) adds a Table VII row at lambda 0.85 when it differs from the listed ones.
    """

    def spec(
        glare: str,
        method: str,
        i: int,
        overrides: tuple[str, ...] = (),
        scene: str | None = None,
        seed: int | None = None,
        slowdown: bool = False,
        mdl: str | None = model,
    ) -> TrialSpec:
        cat, sseed = trial_scene(i)
        return TrialSpec(
            glare=glare,
            method=method,
            scene=scene if scene is not None else cat,
            scene_seed=seed if seed is not None else sseed,
            fusion_overrides=overrides,
            slowdown=slowdown,
            model=mdl,
            width=profile.width,
            height=profile.height,
            min_distance_m=profile.min_distance_m,
            max_distance_m=profile.max_distance_m,
            cameras=profile.cameras,
        )

    tv = {
        (lv, m): [spec(lv, m, i) for i in range(profile.trials_v)]
        for lv in GLARE_LEVELS
        for m in TABLE_V_METHODS + TABLE_V_EXTRA
    }
    # Fig. 4 needs maps and trajectories of one L2 pair for a baseline and DRM+RGF.
    for m in ("baseline_tsdf", "drm_rgf"):
        tv[("L2", m)][0] = replace(tv[("L2", m)][0], keep_maps=True)
    tvi = {label: [spec("L2", m, i, ov) for i in range(profile.trials_vi)] for label, m, ov in TABLE_VI_ROWS}
    for label, m in TABLE_VI_ORACLE_ROWS:
        tvi[label] = [spec("L2", m, i, mdl=ORACLE_MODEL) for i in range(profile.trials_vi)]
    tvii = {
        (lam, tau): [
            spec(
                "L2",
                "drm_rgf",
                i,
                () if (lam, tau) == (0.85, 0.3) else (f"rgf.lambda_={lam}", f"rgf.tau_r={tau}"),
            )
            for i in range(profile.trials_vii)
        ]
        for lam, tau in _table_vii_rows(model_tau_r)
    }
    tviii = {
        (sc, m): [spec("L2", m, len(SCENES) * j + SCENES.index(sc)) for j in range(profile.trials_viii)]
        for sc in SCENES
        for m in TABLE_VIII_METHODS
    }
    tiv: dict[str, list[TrialSpec]] = {}
    if models_dir is not None:
        for stems, label in TABLE_IV_MODELS:
            found = [models_dir / f"{stem}.onnx" for stem in stems if (models_dir / f"{stem}.onnx").exists()]
            if found:
                tiv[label] = [spec("L2", "drm_rgf", i, mdl=str(found[0])) for i in range(profile.trials_iv)]
    tiv["Soft target + Δdepth + multi-view ref. (default)"] = tv[("L2", "drm_rgf")][: profile.trials_iv]
    deg = {
        (sc, sd): [
            spec("L2", "drm_rgf", j, scene=sc, seed=j, slowdown=sd) for j in range(profile.trials_degraded)
        ]
        for sc in DEGRADED_SCENES
        for sd in (False, True)
    }
    # The same with the oracle reliability (Eq. 1 from the clean depth): does the policy help when the
    # trigger does fire?
    deg_o = {
        (sc, sd): [
            spec("L2", "drm_rgf", j, scene=sc, seed=j, slowdown=sd, mdl=ORACLE_MODEL)
            for j in range(profile.trials_degraded)
        ]
        for sc in DEGRADED_SCENES
        for sd in (False, True)
    }
    tv_open = {key: [replace(s, keep_maps=False, open_loop=True) for s in specs] for key, specs in tv.items()}
    return EvalPlan(tv, tvi, tvii, tviii, tiv, deg, deg_o, tv_open)
