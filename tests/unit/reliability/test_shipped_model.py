"""The model file that ships in the repository: loads without torch, matches its metadata."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

from glareguard.services.reliability.estimator import ReliabilityEstimator
from glareguard.services.reliability.model_file import DEFAULT_MODEL_PATH, read_metadata


def test_shipped_model_has_metadata_and_card() -> None:
    assert DEFAULT_MODEL_PATH.is_file()
    meta = read_metadata(DEFAULT_MODEL_PATH)
    assert meta is not None
    assert meta.in_channels == 5 and (meta.input_height, meta.input_width) == (240, 320)
    assert meta.weights == 63_936 and 0.0 < meta.tau_r < 1.0
    assert {"val_auprc", "test_auprc", "real_auprc"} <= set(meta.metrics)
    assert (DEFAULT_MODEL_PATH.parent / "MODEL_CARD.md").is_file()


def test_shipped_model_predicts_at_native_resolution() -> None:
    est = ReliabilityEstimator(threads=1)
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.5, 6.0, (480, 848)).astype(np.float32)
    depth[:40] = 0.0
    r = est.predict(rng.integers(0, 255, (480, 848, 3), dtype=np.uint8), depth, depth)
    assert r.shape == (480, 848) and r.dtype == np.float32
    assert float(r.min()) >= 0.0 and float(r.max()) <= 1.0


def test_loads_and_runs_without_torch() -> None:
    code = (
        "import sys; sys.modules['torch'] = None\n"
        "import numpy as np\n"
        "from services.reliability.estimator import ReliabilityEstimator\n"
        "e = ReliabilityEstimator(threads=1); e.setup()\n"
        "r = e.predict(None, np.full((48, 64), 2.0, np.float32))\n"
        "assert 'torch' not in sys.modules or sys.modules['torch'] is None\n"
        "print(r.shape)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "(48, 64)"


def test_model_info_json_without_torch() -> None:
    code = (
        "import sys; sys.modules['torch'] = None\n"
        "sys.argv = ['glareguard', 'model', 'info']\n"
        "from glareguard.cli.app import main; main()\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )
    assert out.returncode == 0, out.stderr
    info = json.loads(out.stdout)
    assert {"path", "parameters", "gflops", "tau_r", "metrics"} <= set(info)
    assert info["parameters"] == 63_936
