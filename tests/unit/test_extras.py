"""Optional extras: the services and `glareguard up` import none of them; a command that needs one says so."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from glareguard.errors import ConfigError
from glareguard.extras import EXTRAS, require

ROOT = Path(__file__).resolve().parents[2]
# Every module an extra brings, plus what only those pull in (requirements.lock no longer has them).
EXTRA_MODULES = sorted(
    {m for mods in EXTRAS.values() for m in mods}
    | {"contourpy", "kiwisolver", "fontTools", "cycler", "pyparsing", "dateutil", "tzdata"}  # matplotlib
    | {"cffi", "_cffi_backend", "pycparser"}  # cryptography
    | {"lz4", "zstandard", "ruamel", "apsw"}  # rosbags, mcap
)


def _run(code: str) -> subprocess.CompletedProcess[str]:
    # sys.modules[name] = None makes both `import name` and importlib.util.find_spec(name) fail.
    block = "import sys\n" + "".join(f"sys.modules[{m!r}] = None\n" for m in EXTRA_MODULES)
    return subprocess.run(
        [sys.executable, "-c", block + code], cwd=ROOT, capture_output=True, text=True, timeout=120
    )


def test_require_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    with pytest.raises(
        ConfigError,
        match=r"needs the 'plots' extra \(matplotlib missing\): pip install 'glareguard\[plots\]'",
    ):
        require("plots")
    require("ros")  # installed here (requirements-dev.lock has every extra)
    with pytest.raises(KeyError):
        require("nope")


def test_services_and_up_import_without_any_extra() -> None:
    proc = _run(
        "import glareguard.services.source.node, glareguard.services.reliability.node\n"
        "import glareguard.services.fusion.node, glareguard.services.compactor.node\n"
        "import glareguard.services.monitor.node, glareguard.services.monitor.app\n"
        "import glareguard.launch.supervisor, glareguard.launch.service, glareguard.cli.services_cmd\n"
        "from glareguard.cli.app import _register_all\n"
        "_register_all()\n"
        "print('ok')\n"
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "ok"


@pytest.mark.parametrize(
    ("argv", "extra"),
    [
        (["sim", "figures", "--out", "{tmp}/figs"], "plots"),
        (["certs", "--out", "{tmp}/tls"], "deploy"),
        (["bench", "pipeline", "--out", "{tmp}/p.json"], "bench"),
        (["ros", "echo", "--connect", "tcp/127.0.0.1:9"], "ros"),
        (["up", "--ros", "--duration", "1"], "ros"),
    ],
)
def test_commands_name_the_missing_extra(argv: list[str], extra: str, tmp_path: Path) -> None:
    args = [a.format(tmp=tmp_path) for a in argv]
    proc = _run(f"from glareguard.cli.app import main\nsys.argv = ['glareguard', *{args!r}]\nmain()\n")
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and f"pip install 'glareguard[{extra}]'" in lines[0], proc.stderr
    assert not any(tmp_path.iterdir())  # refused before writing anything
