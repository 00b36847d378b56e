"""``glareguard``: one console script, one typer sub-app per area.

Each area lives in its own module under ``glareguard/cli/`` and exposes ``register(app)``; heavy
imports happen inside the commands so ``glareguard --help`` stays fast.
"""

from __future__ import annotations

import importlib
import sys

import typer
from rich.console import Console
from rich.text import Text

from glareguard.errors import GlareguardError

app = typer.Typer(
    name="glareguard",
    help="Glare-resilient navigation costmaps: DRM-Net reliability + reliability-guided fusion.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)
bench_app = typer.Typer(help="Benchmarks: print a table and write JSON.", no_args_is_help=True)
app.add_typer(bench_app, name="bench")

# Modules that add commands; each defines register(app, bench_app).
_COMMAND_MODULES: tuple[str, ...] = ("glareguard.cli.drm_cmd", "glareguard.cli.deploy_cmd", "glareguard.cli.services_cmd", "glareguard.cli.fusion_cmd", "glareguard.cli.ros_cmd", "glareguard.cli.eval_cmd", "glareguard.cli.sim_cmd")


def _register_all() -> None:
    for name in _COMMAND_MODULES:
        module = importlib.import_module(name)
        module.register(app, bench_app)


@app.command()
def version() -> None:
    """Print the glareguard version."""
    from glareguard import __version__

    typer.echo(__version__)


def main() -> None:
    """Entry point: run the CLI, turning glareguard errors into one clear line and exit code 2."""
    _register_all()
    try:
        app()
    except GlareguardError as exc:
        # Text, not markup: messages name extras like "glareguard[ros]" that markup would swallow.
        Console(stderr=True).print(Text("error: ", style="bold red") + Text(str(exc)), highlight=False)
        sys.exit(2)
