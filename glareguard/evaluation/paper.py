"""The paper's reported numbers (Tables III-X), printed beside ours in the report. Not our measurements."""

from __future__ import annotations

# Table III: level -> stream -> (hole %, spike %, RMSE m)
TABLE_III = {
    "L0": {"raw": (1.2, 0.5, 0.022), "drm": (1.1, 0.4, 0.021)},
    "L1": {"raw": (18.5, 9.4, 0.185), "drm": (2.8, 1.2, 0.045)},
    "L2": {"raw": (45.2, 27.6, 0.840), "drm": (5.4, 3.1, 0.082)},
}
# Table IV: row -> (AUPRC, F1, L2 FOR, L2 FSR, stops/10 m, success %)
TABLE_IV = {
    "Binary target + Δdepth + multi-view ref.": (0.81, 0.78, 0.089, 0.843, 1.38, 83.0),
    "Soft target + RGB-D only + multi-view ref.": (0.84, 0.82, 0.074, 0.862, 1.15, 86.8),
    "Soft target + Δdepth + temporal-filter ref. only": (0.73, 0.70, 0.121, 0.806, 2.08, 72.5),
    "Soft target + Δdepth + multi-view ref. (default)": (0.89, 0.87, 0.056, 0.897, 0.85, 91.4),
}
# Table V: level -> method -> (FOR, FSR, stops/10 m, success %)
TABLE_V = {
    "L0": {
        "baseline_tsdf": (0.009, 0.993, 0.12, 100.0),
        "validity_gating": (0.008, 0.993, 0.12, 100.0),
        "spatial_median": (0.008, 0.990, 0.11, 100.0),
        "temporal_rejection": (0.007, 0.991, 0.10, 100.0),
        "drm_rgf": (0.008, 0.995, 0.10, 100.0),
    },
    "L1": {
        "baseline_tsdf": (0.168, 0.792, 2.35, 81.5),
        "validity_gating": (0.125, 0.840, 1.80, 88.0),
        "spatial_median": (0.095, 0.890, 1.20, 92.5),
        "temporal_rejection": (0.080, 0.910, 0.95, 95.0),
        "drm_rgf": (0.024, 0.968, 0.32, 98.2),
    },
    "L2": {
        "baseline_tsdf": (0.432, 0.515, 6.84, 28.6),
        "validity_gating": (0.350, 0.620, 5.10, 45.5),
        "spatial_median": (0.310, 0.650, 4.50, 52.0),
        "temporal_rejection": (0.245, 0.710, 3.20, 68.5),
        "drm_rgf": (0.056, 0.897, 0.85, 91.4),
    },
}
METHOD_LABELS = {
    "baseline_tsdf": "Baseline TSDF",
    "validity_gating": "Validity/range gating",
    "spatial_median": "Spatial median",
    "temporal_rejection": "Temporal rejection",
    "drm_rgf": "DRM+RGF",
    "drm_rgf:rate": "DRM+RGF, variant: reliability as rate",
}
# Table VI: label -> (FOR, FSR, stops/10 m, success %)
TABLE_VI = {
    "Baseline TSDF": (0.432, 0.515, 6.84, 28.6),
    "Weighted-only": (0.185, 0.724, 3.15, 65.2),
    "Gate-only": (0.048, 0.785, 1.10, 85.5),
    "Weighted+Gate (paper, Eq. 3-4)": (0.056, 0.897, 0.85, 91.4),
}
# Table VII: (lambda, tau_R) -> (FOR, FSR, stops/10 m, success %)
TABLE_VII = {
    (0.75, 0.3): (0.082, 0.915, 1.85, 75.5),
    (0.95, 0.3): (0.145, 0.810, 2.60, 62.0),
    (0.85, 0.2): (0.110, 0.920, 1.95, 80.0),
    (0.85, 0.4): (0.035, 0.765, 1.15, 82.5),
    (0.85, 0.3): (0.056, 0.897, 0.85, 91.4),
}
# Table VIII: scene -> method -> (FOR, FSR, stops/10 m, success %)
SCENE_LABELS = {
    "corridor": ("Reflective floor corridor", "Polished epoxy, overhead LED"),
    "glass": ("Glass wall / automatic door", "Transparent glass, side diffuse light"),
    "window": ("Glossy tile with window light", "IR saturation from natural light"),
}
TABLE_VIII = {
    "corridor": {"baseline_tsdf": (0.380, 0.610, 5.50, 35.0), "drm_rgf": (0.045, 0.920, 0.70, 94.5)},
    "glass": {"baseline_tsdf": (0.295, 0.585, 4.80, 42.5), "drm_rgf": (0.068, 0.865, 1.10, 88.0)},
    "window": {"baseline_tsdf": (0.492, 0.415, 8.20, 15.5), "drm_rgf": (0.075, 0.812, 1.45, 85.5)},
}
# Table IX: metric -> (baseline, DRM+RGF) as printed
TABLE_IX = {
    "Paired PLR": ("1.92 ± 0.45", "1.06 ± 0.04"),
    "Paired time-to-goal": ("85.3 s ± 18.2 s", "48.5 s ± 3.1 s"),
    "Paired detour rate": ("68%", "8%"),
    "Global success rate": ("28.6%", "91.4%"),
}
# Table X: method -> (DRM ms, costmap ms, total ms, FPS) on a Jetson Orin Nano (TensorRT FP16)
TABLE_X = {"baseline_tsdf": (None, 10.0, 10.0, 100.0), "drm_rgf": (6.5, 10.0, 16.5, 60.6)}
