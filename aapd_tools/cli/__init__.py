"""The ``aapd`` command line: typer commands, thin over the library."""

from aapd_tools.cli.main import app, main

__all__ = ["app", "main"]
