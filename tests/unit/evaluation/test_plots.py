"""``trajectory_panels``: one panel per kept trial record, written as a PNG; bad input is refused."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from glareguard.evaluation.plots import fig4, trajectory_panels

pytest.importorskip("matplotlib")


def _record(outcome: str, recall: float | None = 0.9) -> dict[str, Any]:
    state = np.full((40, 60), -1, np.int8)
    state[5:35, 5:55] = 0
    state[20, 10:50] = 1
    ref = np.zeros((40, 60), bool)
    ref[20, 10:50] = True
    return {
        "scene": "glass",
        "scene_seed": 4,
        "outcome": outcome,
        "distance_m": 2.5,
        "stops": 1,
        "FOR": 0.04,
        "obstacle_recall": recall,
        "map_state": state.tolist(),
        "map_reference": ref.astype(int).tolist(),
        "resolution_m": 0.05,
        "map_origin": [0.0, 0.0],
        "trajectory": [[0.5, 0.5], [1.0, 0.7], [1.5, 0.6]],
        "ideal_trajectory": [[0.5, 0.5], [1.5, 0.6]],
        "goal": [1.6, 0.6],
    }


@pytest.mark.parametrize("n", [1, 3, 4])
def test_writes_one_png_for_any_number_of_panels(tmp_path: Path, n: int) -> None:
    out = tmp_path / "panels.png"
    glass = np.array([[0.5, 0.95, 0.0, 2.5, 1.05, 2.0]])
    trajectory_panels([(f"m{i}", _record("success")) for i in range(n)], out, "title", glass_boxes=glass)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_record_without_recall_still_plots(tmp_path: Path) -> None:
    out = tmp_path / "fig4.png"
    fig4(_record("timeout", recall=None), _record("success"), out)
    assert out.stat().st_size > 1000


def test_no_panels_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="at least one panel"):
        trajectory_panels([], tmp_path / "x.png", "title")
