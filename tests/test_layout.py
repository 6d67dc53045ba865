"""The package's shape (docs/design.md §2): import rules, size limits, citations.

Read from the source tree with `ast`, so a breach fails here before a reviewer meets it.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "aapd_tools"

MAX_MODULE_LINES = 600
MAX_FUNCTION_LINES = 120
MAX_COMMAND_LINES = 120
#: The simulator's compiled step kernel and the numpy reference step it mirrors.
LONG_FUNCTIONS = {("sim/step_numba.py", "_kernel"), ("sim/step_numpy.py", "step")}
#: cli modules that are not one command each.
CLI_SHARED = {
    "__init__.py",
    "batch.py",
    "common.py",
    "main.py",
    "manpage.py",
    "options.py",
    "tables.py",
}

#: package -> packages it must not import (at module level or inside functions).
FORBIDDEN = {
    "rosio": ("sim", "model", "ingest", "annotate", "report", "reproduce", "workflows", "cli"),
    "annotate": ("sim", "reproduce", "cli"),
    "model": ("sim", "ingest", "rosio", "annotate", "report", "reproduce", "workflows", "cli"),
    "sim": ("model", "ingest", "annotate", "report", "reproduce", "workflows", "cli"),
    "ingest": ("sim", "model", "annotate", "report", "reproduce", "workflows", "cli"),
    "report": ("sim", "ingest", "rosio", "reproduce", "workflows", "cli"),
    # executors run tasks; they warm the model and simulator kernels, and know no job
    "execute": ("ingest", "rosio", "annotate", "report", "reproduce", "workflows", "cli"),
    "tune": ("rosio", "ingest", "annotate", "workflows", "cli"),
}
for _low in ("rosio", "annotate", "model", "sim", "ingest", "report", "execute"):
    FORBIDDEN[_low] += ("tune",)  # nothing below the tuner imports it
OUTSIDE = re.compile(r"DESIGN\.md|aapd-paper\.tex|equ:[a-z_]|table:[A-Za-z0-9_]|fig:\d|alg_fo")

FILES = sorted(PKG.rglob("*.py"))


def _module(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module(p) for p in FILES}


def _imports(path: Path) -> set[str]:
    """Modules of this package that ``path`` imports (``from pkg import submodule`` names
    the submodule only)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    mod = _module(path)
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = mod.split(".") if path.name == "__init__.py" else mod.split(".")[:-1]
                base = base[: len(base) - node.level + 1]
                name = ".".join([*base, node.module] if node.module else base)
            else:
                name = node.module or ""
            subs = {f"{name}.{a.name}" for a in node.names} & MODULES
            out |= subs
            if len(subs) < len(node.names):
                out.add(name)
    return {m for m in out if m in MODULES}


GRAPH = {_module(p): _imports(p) - {_module(p)} for p in FILES}


def _rel(path: Path) -> str:
    return path.relative_to(PKG).as_posix()


def test_no_import_cycle() -> None:
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in GRAPH[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while (w := stack.pop()) != v:
                comp.append(w)
            if comp:
                cycles.append(sorted([v, *comp]))

    for v in sorted(GRAPH):
        if v not in index:
            visit(v)
    assert cycles == []


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_layer_imports(package: str) -> None:
    banned = tuple(f"aapd_tools.{b}" for b in FORBIDDEN[package])
    prefix = f"aapd_tools.{package}"
    bad = sorted(
        f"{mod} imports {dep}"
        for mod, deps in GRAPH.items()
        if mod == prefix or mod.startswith(prefix + ".")
        for dep in deps
        if dep.startswith(banned)
    )
    assert bad == []


def test_no_hidden_import_edges() -> None:
    """No `importlib` look-up and no module ``__getattr__``: every edge is visible."""
    bad = []
    for path in FILES:
        text = path.read_text(encoding="utf-8")
        if "importlib" in text:
            bad.append(f"{_rel(path)}: importlib")
        for node in ast.parse(text).body:
            if isinstance(node, ast.FunctionDef) and node.name == "__getattr__":
                bad.append(f"{_rel(path)}: module __getattr__")
    assert bad == []


def test_module_and_function_sizes() -> None:
    bad = []
    for path in FILES:
        text = path.read_text(encoding="utf-8")
        lines = text.count("\n")
        rel = _rel(path)
        if lines > MAX_MODULE_LINES:
            bad.append(f"{rel}: {lines} lines")
        if rel.startswith("cli/") and path.name not in CLI_SHARED and lines >= MAX_COMMAND_LINES:
            bad.append(f"{rel}: command file of {lines} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                n = (node.end_lineno or node.lineno) - node.lineno + 1
                if n > MAX_FUNCTION_LINES and (rel, node.name) not in LONG_FUNCTIONS:
                    bad.append(f"{rel}:{node.lineno} {node.name}: {n} lines")
    assert bad == []


def test_citations_lead_somewhere() -> None:
    """Cite the paper's Eq./Table/Fig./§ and the project's docs/, never a file outside it."""
    paths = [*FILES, ROOT / "README.md"]
    bad = [
        f"{p.relative_to(ROOT)}:{i}"
        for p in paths
        for i, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1)
        if OUTSIDE.search(line)
    ]
    assert bad == []
    for name in ("design.md", "decisions.md"):
        assert (ROOT / "docs" / name).is_file()


def _strings(tree: ast.AST) -> list[str]:
    """Every string literal of a module (an f-string's literal parts joined)."""
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.JoinedStr):
            out.append("".join(v.value for v in node.values if isinstance(v, ast.Constant)))
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            out.append(node.value)
    return out


def test_cited_decisions_exist() -> None:
    """Every (docs/decisions.md, "Title") the code cites is a heading of that file."""
    have = {
        line[3:].strip()
        for line in (ROOT / "docs" / "decisions.md").read_text(encoding="utf-8").splitlines()
        if line.startswith("## ")
    }
    cite = re.compile(r'decisions\.md,\s*"([^"]+)"')
    missing = set()
    for path in FILES:
        for text in _strings(ast.parse(path.read_text(encoding="utf-8"))):
            missing |= {
                f"{_rel(path)}: {t}"
                for m in cite.findall(text)
                if (t := " ".join(m.split())) not in have
            }
    assert missing == set()


#: The library surface: what README "Library use" and aapd_tools' docstring document.
PUBLIC_API = [
    "__version__",
    "evaluate",
    "load_recording",
    "make_detector",
    "simulate",
    "train_repertoire",
]
#: Machinery the model package no longer re-exports (importable from its module).
MODEL_INTERNALS = {"offsets", "n_offsets", "specificity_batch", "plan_channels", "Above"}


def test_public_api_is_listed() -> None:
    import aapd_tools
    import aapd_tools.model
    import aapd_tools.model.detect

    assert aapd_tools.__all__ == PUBLIC_API
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    section = readme.split("## Library use", 1)[1].split("\n## ", 1)[0]
    assert [n for n in PUBLIC_API[1:] if f"`{n}`" not in section] == []
    assert {"AapdDetector", "make_detector"} <= set(aapd_tools.model.__all__)
    assert MODEL_INTERNALS & set(aapd_tools.model.__all__) == set()
    # one way to detect: a detector's ``detect`` (no module-level ``detect`` beside it)
    assert not hasattr(aapd_tools.model.detect, "detect")
    for name in PUBLIC_API[1:]:  # each entry point carries a runnable example
        assert ">>> " in (getattr(aapd_tools, name).__doc__ or ""), name
