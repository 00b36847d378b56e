"""The layers of the tree, checked: one installed namespace (glareguard), no import of the top-level
folders services/ and schemas/ under their own names, no import cycle between areas and no import from a
lower layer into a higher one. The layers, lowest first (docs/architecture.md):

0. core: errors, extras, camera, settings, metrics, recording, reference, sim (numpy in, numpy out)
1. the wire: glareguard.schemas
2. wire libraries: bus (the transport and what every node shares), ros, interop
3. the services: glareguard.services.* (each a pure core and a thin node)
4. what runs services or uses their cores: launch, navsim, training
5. tools built on those: bench, evaluation, deploy
6. the command line: cli, __main__
"""

from __future__ import annotations

import ast
import subprocess
import sys
import zipfile
from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LAYERS: dict[str, int] = {
    **dict.fromkeys(
        [
            "glareguard",
            "errors",
            "extras",
            "camera",
            "settings",
            "metrics",
            "recording",
            "reference",
            "sim",
            "models",
        ],
        0,
    ),
    "schemas": 1,
    **dict.fromkeys(["bus", "ros", "interop"], 2),
    "services": 3,
    **dict.fromkeys(["launch", "navsim", "training"], 4),
    **dict.fromkeys(["bench", "evaluation", "deploy"], 5),
    **dict.fromkeys(["cli", "__main__"], 6),
}


def _modules() -> dict[str, Path]:
    """Every module of the installed package, named as it is imported (glareguard.services...)."""
    mods: dict[str, Path] = {}
    for top, prefix in (
        ("glareguard", "glareguard"),
        ("services", "glareguard.services"),
        ("schemas", "glareguard.schemas"),
    ):
        for p in (ROOT / top).rglob("*.py"):
            if top == "glareguard" and p.relative_to(ROOT / top).parts[0] in ("services", "schemas"):
                continue  # the symlinks: counted under their real folders
            parts = list(p.relative_to(ROOT / top).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            mods[".".join([prefix, *parts])] = p
    return mods


def _area(module: str) -> str:
    """glareguard.services.fusion.node -> services.fusion; glareguard.bus.ring -> bus."""
    parts = module.split(".")[1:]
    if not parts:
        return "glareguard"
    if parts[0] == "services" and len(parts) > 1:
        return f"services.{parts[1]}"
    return parts[0]


def _imports(path: Path) -> list[str]:
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.append(node.module)
    return out


def _edges() -> dict[str, set[str]]:
    edges: dict[str, set[str]] = defaultdict(set)
    for mod, path in _modules().items():
        for name in _imports(path):
            if name.split(".")[0] == "glareguard" and _area(name) != _area(mod):
                edges[_area(mod)].add(_area(name))
    return edges


def test_nothing_imports_the_top_level_folders_under_their_own_names() -> None:
    offenders = []
    for path in [*ROOT.glob("glareguard/**/*.py"), *ROOT.glob("services/**/*.py"), *ROOT.glob("schemas/**/*.py"),
                 *ROOT.glob("tests/**/*.py"), *ROOT.glob("scripts/*")]:  # fmt: skip
        if path.is_file() and (
            path.suffix == ".py" or path.read_text(errors="ignore").startswith("#!/usr/bin/env python")
        ):
            offenders += [
                f"{path.relative_to(ROOT)}: {n}"
                for n in _imports(path)
                if n.split(".")[0] in ("services", "schemas")
            ]
    assert offenders == []


def test_every_area_has_a_layer() -> None:
    areas = {_area(m) for m in _modules()}
    assert {a.split(".")[0] for a in areas} <= set(LAYERS)


def test_no_import_goes_up_a_layer() -> None:
    upward = [
        f"{a} (layer {LAYERS[a.split('.')[0]]}) -> {b} (layer {LAYERS[b.split('.')[0]]})"
        for a, targets in _edges().items()
        for b in targets
        if LAYERS[b.split(".")[0]] > LAYERS[a.split(".")[0]]
    ]
    assert upward == []


def test_no_import_cycle_between_areas() -> None:
    edges = _edges()
    cycles = []
    for start in edges:
        stack, seen = [(start, [start])], set()
        while stack:
            node, path = stack.pop()
            for nxt in edges.get(node, ()):
                if nxt == start:
                    cycles.append(" -> ".join([*path, start]))
                elif nxt not in seen:
                    seen.add(nxt)
                    stack.append((nxt, [*path, nxt]))
    assert cycles == []


@pytest.mark.slow
def test_the_wheel_installs_one_top_level_package(tmp_path: Path) -> None:
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(tmp_path), str(ROOT)],
        check=True,
        capture_output=True,
    )  # fmt: skip
    (wheel,) = tmp_path.glob("glareguard-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert {n.split("/")[0] for n in names} == {
        "glareguard",
        wheel.name.split("-")[0] + "-" + wheel.name.split("-")[1] + ".dist-info",
    }
    assert "glareguard/services/fusion/engine.py" in names and "glareguard/schemas/asyncapi.yaml" in names
    assert "glareguard/models/drm_net.onnx" in names
