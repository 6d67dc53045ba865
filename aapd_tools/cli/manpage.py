"""Help that reads like a man page: ``Usage: aapd detect INPUT... --out FILE [OPTIONS]``.

Every command is an `AapdCommand`: plain text (no boxes, no markup: the help is cheap to
print), a usage line naming the arguments and the required options, then the arguments
and the options, each with its value word (``FILE``, ``N``, ``motor|sensor|both``; a flag
has none) and its default. Only typer is imported here (``aapd --help`` loads this file).
"""

from __future__ import annotations

from typing import Any

from typer import _click as click  # typer vendors click: its Context and formatter are these
from typer.core import TyperArgument, TyperCommand, TyperOption

__all__ = ["AapdCommand", "ManContext", "value_word"]

#: typer's type words -> the value words of the help.
_WORDS = {
    "<path>": "PATH",
    "<int>": "N",
    "<int range>": "N",
    "<float>": "X",
    "<float range>": "X",
    "<str>": "TEXT",
}


def value_word(param: Any, ctx: Any) -> str:
    """The word after an option in the help: its metavar, a choice list, or a type word."""
    if param.metavar is not None:
        return str(param.metavar)
    shown = str(param.display_type(ctx))
    if shown in _WORDS:
        return _WORDS[shown]
    return shown.removeprefix("<").removesuffix(">").replace("list[", "").replace("]", "")


def _argument_word(param: TyperArgument, ctx: Any) -> str:
    word = value_word(param, ctx) if param.metavar is not None else str(param.name).upper()
    return word + ("..." if param.nargs != 1 else "")


#: Stands in for "-" while the help is wrapped: textwrap breaks lines after an ASCII
#: hyphen ("train-" / "repertoire"), never after U+2011, the non-breaking one.
_NB_HYPHEN = "\u2011"


class _ManFormatter(click.HelpFormatter):
    """click's formatter, wrapping lines at spaces only (never inside a hyphenated word)."""

    def write(self, string: str) -> None:
        """Add text to the buffer, with the real hyphens back."""
        super().write(string.replace(_NB_HYPHEN, "-"))

    def write_text(self, text: str) -> None:
        """A wrapped paragraph."""
        super().write_text(text.replace("-", _NB_HYPHEN))

    def write_dl(self, rows: Any, col_max: int = 30, col_spacing: int = 2) -> None:
        """A definition list (arguments, options), its second column wrapped."""
        rows = [(first, second.replace("-", _NB_HYPHEN)) for first, second in rows]
        super().write_dl(rows, col_max, col_spacing)


class ManContext(click.Context):
    """A context whose help formatter never wraps inside a hyphenated word."""

    formatter_class = _ManFormatter


class AapdCommand(TyperCommand):
    """A typer command whose help is a man page (module docstring)."""

    context_class = ManContext

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs["rich_markup_mode"] = None
        super().__init__(*args, **kwargs)

    def collect_usage_pieces(self, ctx: Any) -> list[str]:
        """Arguments (``[...]`` when optional), required options, then ``[OPTIONS]``."""
        pieces = []
        for p in self.get_params(ctx):
            if isinstance(p, TyperArgument):
                word = _argument_word(p, ctx)
                pieces.append(word if p.required else f"[{word}]")
            elif isinstance(p, TyperOption) and p.required:
                pieces.append(f"{p.opts[0]} {value_word(p, ctx)}")
        return [*pieces, "[OPTIONS]"]

    def format_options(self, ctx: Any, formatter: Any) -> None:
        """An Arguments section and an Options section, each option with its default."""
        args, opts = [], []
        for p in self.get_params(ctx):
            if getattr(p, "hidden", False):
                continue
            if isinstance(p, TyperArgument):
                args.append((_argument_word(p, ctx), p.help or ""))
            elif isinstance(p, TyperOption):
                opts.append(self._option_row(p, ctx))
        for title, rows in (("Arguments", args), ("Options", opts)):
            if rows:
                with formatter.section(title):
                    formatter.write_dl(rows)

    @staticmethod
    def _option_row(p: TyperOption, ctx: Any) -> tuple[str, str]:
        name = ", ".join(p.opts)
        if not p.is_flag:
            name += f" {value_word(p, ctx)}"
        extra = []
        default = p.default
        if p.required:
            extra.append("required")
        elif not p.is_flag and default is not None and p.show_default is not False:
            if isinstance(default, list | tuple):
                default = " ".join(str(d) for d in default)
            text = getattr(default, "value", default)
            extra.append(f"default: {text}")
        help_text = p.help or ""
        if extra:
            help_text = f"{help_text} [{'; '.join(extra)}]".strip()
        return name, help_text
