"""A recording's info.yaml, read on its own (training picks the reference from it)."""

from pathlib import Path

import pytest

from glareguard.errors import RecordingError
from glareguard.recording import read_info


def test_read_info(tmp_path: Path) -> None:
    assert read_info(tmp_path) == {}
    (tmp_path / "info.yaml").write_text("scene: tabletop\nglare: L0\n", encoding="utf-8")
    assert read_info(tmp_path) == {"scene": "tabletop", "glare": "L0"}
    (tmp_path / "info.yaml").write_text("- a list\n", encoding="utf-8")
    with pytest.raises(RecordingError, match="mapping"):
        read_info(tmp_path)
    (tmp_path / "info.yaml").write_text("scene: [unclosed\n", encoding="utf-8")
    with pytest.raises(RecordingError, match="not valid YAML"):
        read_info(tmp_path)
