"""``glareguard eval --compare-cameras``: one tiny trial per rig size, the rigs recorded in multicam.json."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

from tests.unit.cli.conftest import CliResult, assert_refused

Cli = Callable[..., CliResult]


def test_compare_cameras_writes_the_rigs_and_one_row_per_setting(cli: Cli, tmp_path: Path) -> None:
    out = tmp_path / "mc"
    args = ("--profile", "tiny", "--methods", "validity_gating", "--trials", "1", "--out", out)
    code, stdout, stderr = cli("eval", "--compare-cameras", "1,3", *args)
    assert code == 0, (stdout, stderr)
    res = json.loads((out / "multicam.json").read_text())
    assert res["rigs"] == {"1": ["front"], "3": ["front", "left", "right"]}
    rows = {r["cameras"]: r for r in res["settings"]}
    assert set(rows) == {1, 3} and all(r["trials"] == 1 and r["failed"] == 0 for r in rows.values())
    assert rows[3]["rig"] == ["front", "left", "right"] and rows[1]["rig"] == ["front"]
    assert [t["cameras"] for t in res["trials"]] == [1, 3]
    assert all(t["outcome"] in ("success", "collision", "timeout") for t in res["trials"])
    # the rig observes more of the scene than the front camera on the same task
    assert rows[3]["region_free_cells"] > rows[1]["region_free_cells"]
    assert "r_scores" not in (out / "multicam_records.jsonl").read_text()


def test_refuses_a_rig_the_standard_rig_does_not_have(cli: Cli, tmp_path: Path) -> None:
    out = tmp_path / "e"
    assert_refused(
        cli("eval", "--profile", "tiny", "--cameras", "5", "--out", out), "cameras must lie in 1..4"
    )
    assert_refused(cli("eval", "--compare-cameras", "1,9", "--out", out), "got 9")
    assert_refused(cli("eval", "--compare-cameras", "1,x", "--out", out), "1,x")
    assert not out.exists()
