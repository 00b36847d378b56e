from pathlib import Path

import pytest
from pydantic import BaseModel

from glareguard.errors import ConfigError
from glareguard.settings import apply_overrides, load_settings


class Inner(BaseModel):
    tau_r: float = 0.3


class Outer(BaseModel):
    name: str = "x"
    inner: Inner = Inner()


def test_defaults_without_file() -> None:
    assert load_settings(Outer).inner.tau_r == 0.3


def test_file_plus_override(tmp_path: Path) -> None:
    f = tmp_path / "s.yaml"
    f.write_text("name: robot1\ninner:\n  tau_r: 0.4\n")
    s = load_settings(Outer, f, ["inner.tau_r=0.25"])
    assert s.name == "robot1"
    assert s.inner.tau_r == 0.25


@pytest.mark.parametrize("override", ["novalue", "=3"])
def test_bad_override_form(override: str) -> None:
    with pytest.raises(ConfigError, match="key.sub=value"):
        apply_overrides({}, [override])


def test_missing_file_names_it(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="nope.yaml"):
        load_settings(Outer, tmp_path / "nope.yaml")


def test_invalid_value_is_config_error(tmp_path: Path) -> None:
    f = tmp_path / "s.yaml"
    f.write_text("inner:\n  tau_r: not-a-number\n")
    with pytest.raises(ConfigError, match="tau_r"):
        load_settings(Outer, f)


def test_non_mapping_file(tmp_path: Path) -> None:
    f = tmp_path / "s.yaml"
    f.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="mapping"):
        load_settings(Outer, f)


def test_error_is_one_line_naming_key_value_and_origin(tmp_path: Path) -> None:
    f = tmp_path / "s.yaml"
    f.write_text("inner:\n  tau_r: not-a-number\n")
    with pytest.raises(ConfigError) as info:
        load_settings(Outer, f, label="fusion")
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith("invalid fusion settings: inner.tau_r='not-a-number'")
    assert f"(from {f})" in msg


def test_error_names_the_override_or_the_flag_behind_it() -> None:
    class Strict(BaseModel):
        model_config = {"extra": "forbid"}
        rate: float = 1.0

    with pytest.raises(ConfigError, match=r"nosuchkey=1 \(from --set nosuchkey=1\): Extra inputs"):
        load_settings(Strict, None, ["nosuchkey=1"])
    with pytest.raises(ConfigError, match=r"rate='fast' \(from --rate\)"):
        load_settings(Strict, None, ["rate=fast"], origins={"rate": "--rate"})
