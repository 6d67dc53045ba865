"""The ``aapd`` application: one module per command, registered here.

Each command module exposes a function ``register(app)`` that adds its commands; a
command checks its arguments, calls one library function and catches only
`aapd_tools.errors.AapdError` (through `aapd_tools.cli.common.handle_errors`).
"""

from __future__ import annotations

import importlib
import sys

import typer

from aapd_tools import __version__

__all__ = ["app", "main"]

app = typer.Typer(
    name="aapd",
    help="Find degrading robots in swarm logs with the AAPD model.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

#: Command modules under aapd_tools.cli, in the order they appear in --help.
COMMAND_MODULES = (
    "simulate",
    "ingest",
    "detect",
    "repertoire",
    "report",
    "demo",
    "reproduce",
)


def _version(value: bool) -> None:
    if value:
        sys.stdout.write(f"aapd {__version__}\n")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version."
    ),
) -> None:
    """Find degrading robots in swarm logs with the AAPD model."""


for _name in COMMAND_MODULES:
    try:
        _module = importlib.import_module(f"aapd_tools.cli.{_name}")
    except ModuleNotFoundError as _err:  # a command not built yet
        if _err.name != f"aapd_tools.cli.{_name}":
            raise
        continue
    _module.register(app)


def main() -> None:
    """Console-script entry point."""
    app()
