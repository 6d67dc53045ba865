"""The ``aapd`` application: one module per command, registered here.

Each command module exposes a function ``register(app)`` that adds its commands; a
command checks its arguments, calls one library function (imported inside the command,
so ``aapd --help`` loads only the command line: typer and the words of
`aapd_tools.vocab`) and catches only `aapd_tools.errors.AapdError` (through
`aapd_tools.cli.common.handle_errors`). Help is plain text, a man page
(`aapd_tools.cli.manpage`; docs/decisions.md, "Start-up and help"). Every command
module is imported here by name: one that cannot be imported is an error.
"""

from __future__ import annotations

import sys
from typing import Any

import typer

from aapd_tools import __version__, interrupt
from aapd_tools.cli import (
    common,
    demo,
    detect,
    fit,
    ingest,
    repertoire,
    report,
    reproduce,
    simulate,
    tune,
    watch,
)

__all__ = ["app", "main"]

app = typer.Typer(
    name="aapd",
    help="Find degrading robots in swarm logs with the AAPD model.",
    epilog="Results go to stdout, progress and warnings to stderr; every command takes "
    "--json (one JSON object on stdout). 'aapd COMMAND --help' for a command's options.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)

#: Command modules, in the order they appear in --help.
COMMAND_MODULES = (
    simulate, ingest, detect, watch, fit, repertoire, report, demo, reproduce, tune,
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


for _module in COMMAND_MODULES:
    _module.register(app)


def _help_page(command: Any, args: list[str]) -> str | None:
    """The help page of ``aapd --help`` / ``aapd CMD ... --help``, made without parsing.

    typer coerces every parameter it parses through pydantic, whose import alone takes
    most of the 0.3 s start-up bar (benchmarks/bench_cli_startup.py); a help page needs
    none of that, so it is formatted straight from the command. Anything else (or an
    unknown command) goes through typer as usual.
    """
    from aapd_tools.cli.manpage import ManContext as Context

    if "--help" not in args or "--" in args[: args.index("--help")]:
        return None
    before = args[: args.index("--help")]
    root = Context(command, info_name="aapd")
    if not before:
        return str(command.get_help(root))
    sub = command.commands.get(before[0]) if hasattr(command, "commands") else None
    if sub is None:
        return None
    return str(sub.get_help(Context(sub, info_name=before[0], parent=root)))


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point.

    Runs the app outside click's standalone mode so that a usage error (a bad option
    value, an unknown option, a missing argument) prints one line ``error: ...`` on
    stderr and exits 2, like every other user error, instead of a usage box. As the
    console script it turns SIGINT and SIGTERM into one line ``error: interrupted`` and
    exit 130 / 143, with every worker stopped (`aapd_tools.interrupt`).
    """
    if argv is None:
        interrupt.install()
    try:
        _main(argv)
    except KeyboardInterrupt as err:  # outside a command (parsing, start-up, settling)
        interrupt.say()
        raise SystemExit(interrupt.code_of(err)) from None
    finally:
        interrupt.ending()


def _main(argv: list[str] | None) -> None:
    from typer.exceptions import TyperException

    command = typer.main.get_command(app)
    args = sys.argv[1:] if argv is None else list(argv)
    page = _help_page(command, args)
    if page is not None:
        sys.stdout.write(page + "\n")
        raise SystemExit(0)
    common.CONSOLE_SCRIPT["on"] = argv is None
    if argv is None:
        from aapd_tools.provenance import set_command

        set_command(args)  # outputs' metadata name their command (aapd.command)
    try:
        code = command.main(args=argv, prog_name="aapd", standalone_mode=False)
    except TyperException as err:
        if type(err).__name__ == "NoArgsIsHelpError":  # bare `aapd` (or group): the help
            sys.stdout.write(err.format_message() + "\n")
            raise SystemExit(0) from None
        if hasattr(err, "format_message"):
            text = " ".join(err.format_message().split())
            ctx = getattr(err, "ctx", None)
            if ctx is not None:
                text = f"{text} (see '{ctx.command_path} --help')"
            sys.stderr.write(f"error: {text}\n")
            code = getattr(err, "exit_code", 2) or 2
            if "--json" in args:  # a script asked for JSON: it gets JSON, even here
                common.RUNNING["log"] = None  # no command ran: no warnings
                common.print_refusal(text, code)
            raise SystemExit(code) from None
        raise
    except typer.Abort as err:
        if isinstance(err.__cause__, KeyboardInterrupt):  # click's own catch of one
            raise err.__cause__ from None
        sys.stderr.write("error: aborted\n")
        raise SystemExit(130) from None
    finally:  # the process ends: no collection pass over the run's objects at exit
        common.settle()
    raise SystemExit(code if isinstance(code, int) else 0)
