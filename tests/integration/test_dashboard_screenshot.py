"""scripts/screenshot-dashboard in headless Chromium (skipped where chromium is not installed): the
dashboard of a demo monitor whose costmaps are mostly ungated renders, with its red degraded banner."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

ROOT = Path(__file__).resolve().parents[2]
BROWSERS = ("chromium", "chromium-browser", "google-chrome")
DEGRADED_RGB = (0xB7, 0x1C, 0x1C)


@pytest.mark.slow
@pytest.mark.timeout(300)
@pytest.mark.skipif(not any(shutil.which(b) for b in BROWSERS), reason="chromium is not installed")
def test_screenshot_of_a_degraded_dashboard(tmp_path: Path) -> None:
    out = tmp_path / "dashboard.png"
    proc = subprocess.run(
        [str(ROOT / "scripts" / "screenshot-dashboard"), str(out), "ungated"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=280,
        check=False,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    img = np.asarray(Image.open(out).convert("RGB"))
    assert img.shape == (900, 1400, 3)
    colours = np.unique(img.reshape(-1, 3), axis=0)
    assert len(colours) > 200  # text, tiles, the costmap and the overlay, not a blank page
    banner = np.all(img[:60] == DEGRADED_RGB, axis=-1).mean()
    assert banner > 0.5, f"the degraded banner covers {banner:.0%} of the top rows"
    costmap = Image.open(tmp_path / "dashboard-costmap.png")
    assert costmap.width > 400 and costmap.height > 400
