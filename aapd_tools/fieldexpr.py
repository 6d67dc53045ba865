"""Field expressions: which number of a message a column or a channel field is.

One grammar serves the topic map's ``[fields]`` and channel files (`aapd_tools.channels`)::

    expr    := product
    product := unary ("*" unary)*          # voltage*current
    unary   := "-" unary | atom
    atom    := "abs(" expr ")" | NUMBER | path | "(" expr ")"
    path    := NAME step*                  # pose.pose.position.z
    step    := "." NAME | "." INT          # position.0 (the topic map's old form)
             | "[" INT "]"                 # effort[2], data[0], status[1].voltage
             | "[name=" VALUE "]"          # effort[name=front_left] (JointState by name)

``[name=V]`` picks the element whose sibling ``name`` array (the same message level:
JointState's ``name``) holds V; a message without that name gives no value there.
`parse` refuses a bad expression with one line naming it (`ConfigError`). Evaluation
lives with the decoder (`aapd_tools.ingest.collect`): this module only parses, so the
model and the CLI can read channel files without the ingest layer.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from aapd_tools.errors import ConfigError

__all__ = ["Abs", "Const", "Expr", "Neg", "Path", "Product", "Step", "parse", "plain_path"]


@dataclass(frozen=True)
class Step:
    """One step of a path: a field ``name``, an element ``index``, or ``select`` by name."""

    name: str | None = None
    index: int | None = None
    select: str | None = None


@dataclass(frozen=True)
class Path:
    """A field path (``steps`` from the message root)."""

    steps: tuple[Step, ...]


@dataclass(frozen=True)
class Abs:
    """``abs(arg)``."""

    arg: Expr


@dataclass(frozen=True)
class Neg:
    """``-arg``."""

    arg: Expr


@dataclass(frozen=True)
class Const:
    """A number."""

    value: float


@dataclass(frozen=True)
class Product:
    """``a*b*...``."""

    factors: tuple[Expr, ...]


Expr = Path | Abs | Neg | Const | Product

_TOKEN = re.compile(
    r"\s*(?:(?P<num>\d+(?:\.\d+)?(?:[eE][-+]?\d+)?)"
    r"|(?P<name>[A-Za-z_][A-Za-z0-9_]*)|(?P<sel>\[name=(?P<val>[^\]]+)\])|(?P<op>[.\[\]()*-]))"
)


def _tokens(text: str, what: str) -> list[tuple[str, str]]:
    out: list[tuple[str, str]] = []
    pos = 0
    text = text.rstrip()
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None or m.end() == pos:
            _bad(what, text, f"unexpected {text[pos:].strip()[:10]!r}")
        assert m is not None
        pos = m.end()
        kind = m.lastgroup if m.lastgroup != "val" else "sel"
        if kind == "sel":
            out.append(("sel", m.group("val").strip().strip("'\"")))
        else:
            out.append((str(kind), m.group(kind or "op")))
    return out


def _bad(what: str, text: str, why: str) -> None:
    msg = f"{what}: bad field expression {text!r} ({why})"
    raise ConfigError(msg)


class _Parser:
    def __init__(self, text: str, what: str) -> None:
        self.text, self.what = text, what
        self.toks = _tokens(text, what)
        self.i = 0

    def peek(self) -> tuple[str, str] | None:
        return self.toks[self.i] if self.i < len(self.toks) else None

    def take(self) -> tuple[str, str]:
        tok = self.peek()
        if tok is None:
            self.fail("it ends too early")
        assert tok is not None
        self.i += 1
        return tok

    def fail(self, why: str) -> None:
        _bad(self.what, self.text, why)

    def expect(self, op: str) -> None:
        tok = self.take()
        if tok != ("op", op):
            self.fail(f"expected {op!r}, got {tok[1]!r}")

    def expr(self) -> Expr:
        factors = [self.unary()]
        while self.peek() == ("op", "*"):
            self.i += 1
            factors.append(self.unary())
        return factors[0] if len(factors) == 1 else Product(tuple(factors))

    def unary(self) -> Expr:
        if self.peek() == ("op", "-"):
            self.i += 1
            return Neg(self.unary())
        return self.atom()

    def atom(self) -> Expr:
        kind, text = self.take()
        if kind == "num":
            return Const(float(text))
        if (kind, text) == ("op", "("):
            inner = self.expr()
            self.expect(")")
            return inner
        if kind != "name":
            self.fail(f"unexpected {text!r}")
        if text == "abs" and self.peek() == ("op", "("):
            self.i += 1
            inner = self.expr()
            self.expect(")")
            return Abs(inner)
        return self.path(text)

    def path(self, first: str) -> Path:
        steps = [Step(name=first)]
        while (tok := self.peek()) is not None:
            if tok == ("op", "."):
                self.i += 1
                kind, text = self.take()
                if kind == "name":
                    steps.append(Step(name=text))
                elif kind == "num" and all(p.isdigit() for p in text.split(".")):
                    steps.extend(Step(index=int(p)) for p in text.split("."))  # a.0.1
                else:
                    self.fail(f"expected a field name after '.', got {text!r}")
            elif tok == ("op", "["):
                self.i += 1
                kind, text = self.take()
                if kind != "num" or not text.isdigit():
                    self.fail(f"expected an element number or name=... in [], got {text!r}")
                self.expect("]")
                steps.append(Step(index=int(text)))
            elif tok[0] == "sel":
                self.i += 1
                steps.append(Step(select=tok[1]))
            else:
                break
        return Path(tuple(steps))


def parse(text: object, what: str = "field") -> Expr:
    """Parse a field expression (module docstring).

    Args:
        text: the expression.
        what: where it was written (``channels.wheel.fields``), for the error.

    Raises:
        ConfigError: not a string, empty, or not in the grammar (one line naming it).
    """
    if not isinstance(text, str) or not text.strip():
        msg = f"{what}: a field expression must be a non-empty string, got {text!r}"
        raise ConfigError(msg)
    p = _Parser(text, what)
    out = p.expr()
    if p.peek() is not None:
        p.fail(f"unexpected {p.peek()[1]!r}")  # type: ignore[index]
    return out


def plain_path(expr: Expr) -> str | None:
    """The dotted path of a path of names only (``twist.twist.linear.x``), else None."""
    if isinstance(expr, Path) and all(s.name is not None for s in expr.steps):
        return ".".join(str(s.name) for s in expr.steps)
    return None


def paths_of(expr: Expr) -> list[Path]:
    """Every path an expression reads."""
    if isinstance(expr, Path):
        return [expr]
    if isinstance(expr, Abs | Neg):
        return paths_of(expr.arg)
    if isinstance(expr, Product):
        return [p for f in expr.factors for p in paths_of(f)]
    return []


__all__ += ["paths_of"]
