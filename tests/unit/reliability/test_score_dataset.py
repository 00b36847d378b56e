"""`glareguard reliability`: one uint16 PNG per depth frame, odd inputs handled and reported."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from glareguard.services.reliability.estimator import ReliabilityEstimator
from glareguard.services.reliability.score_dataset import read_list, score_dataset


def _dataset(root: Path) -> Path:
    ds = root / "rec"
    (ds / "depth").mkdir(parents=True)
    (ds / "rgb").mkdir()
    d0 = np.full((20, 30), 2500, dtype=np.uint16)  # 2.5 m at scale 1000
    Image.fromarray(d0).save(ds / "depth" / "000000.png")
    d1 = np.full((20, 30), 1.0, dtype=np.float32)
    d1[0, :5] = np.nan
    np.save(ds / "depth" / "000001.npy", d1)
    Image.fromarray(np.zeros((40, 60, 3), np.uint8)).save(ds / "rgb" / "000000.png")  # other resolution
    (ds / "depth.txt").write_text("# t file\n0.0 depth/000000.png\n1.0 depth/000001.npy\n", encoding="utf-8")
    (ds / "rgb.txt").write_text("0.005 rgb/000000.png\n", encoding="utf-8")  # frame 1 has no colour
    (ds / "camera.yaml").write_text("depth_scale: 1000.0\n", encoding="utf-8")
    return ds


def test_scores_every_frame_and_reports(tmp_path: Path, tiny_model: Path) -> None:
    ds = _dataset(tmp_path)
    out = tmp_path / "out"
    rep = score_dataset(ds, out, ReliabilityEstimator(tiny_model, threads=1))
    assert [p.name for p in rep.written] == ["000000.png", "000001.png"]
    r0 = np.asarray(Image.open(out / "000000.png"))
    assert r0.dtype == np.uint16 and r0.shape == (20, 30)
    # tiny model: sigmoid(mean(0, 0, 0, 2.5 / 5, 0)) = sigmoid(0.1)
    assert abs(int(r0[5, 5]) - round(65535 / (1 + np.exp(-0.1)))) <= 1
    assert rep.missing_rgb == 1 and rep.rgb_resized == 1
    assert rep.nonfinite_frames == 1 and rep.nonfinite_pixels == 5
    text = " ".join(rep.notes)
    assert "no colour frame" in text and "NaN" in text and "resolution" in text


def test_read_list_skips_comments(tmp_path: Path) -> None:
    p = tmp_path / "l.txt"
    p.write_text("# c\n\n1.5 a.png\n", encoding="utf-8")
    assert read_list(p) == [(1.5, "a.png")]
