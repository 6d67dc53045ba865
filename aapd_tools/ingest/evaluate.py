"""Field expressions (`aapd_tools.fieldexpr`) evaluated on decoded messages.

Two forms, as the decoder has two paths (`aapd_tools.ingest.collect`): `on_layout`
takes every message of one fixed layout at once (numpy over the raw rows), `on_object`
one deserialised message. Both give the value and the field it resolved to in words
(``effort[name=front_left]`` -> ``effort[2]``), which ``aapd ingest --explain`` shows;
a path that is not in the message gives None (the caller reports it, never a default).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from aapd_tools.fieldexpr import Abs, Const, Expr, Neg, Path, Product, Step
from aapd_tools.rosio.serde import Layout, gather

__all__ = ["on_layout", "on_object"]

Note = Callable[[str], None] | None


def _join(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


def _words(steps: tuple[Step, ...]) -> str:
    out = ""
    for s in steps:
        if s.name is not None:
            out = _join(out, s.name)
        elif s.index is not None:
            out += f"[{s.index}]"
        else:
            out += f"[name={s.select}]"
    return out


def _has_prefix(leaves: dict, cand: str) -> bool:
    if cand in leaves:
        return True
    head = cand + "."
    return any(k.startswith(head) for k in leaves)


def _path_layout(path: Path, layout: Layout, rows: np.ndarray, note: Note) -> np.ndarray | None:
    leaves = layout.leaves
    prefix = ""
    last = len(path.steps) - 1
    for i, step in enumerate(path.steps):
        if step.name is not None:
            prefix = _join(prefix, step.name)
            continue
        leaf = leaves.get(prefix)
        if step.index is not None:
            cand = _join(prefix, str(step.index))
            if _has_prefix(leaves, cand):
                prefix = cand
                continue
            if i != last or leaf is None or leaf.dtype == "str" or leaf.count <= step.index:
                return None
            vals = gather(leaf, rows).reshape(rows.shape[0], -1)
            if note:
                note(f"{prefix}[{step.index}]")
            return vals[:, step.index].astype(np.float64)
        # [name=V]: the element whose sibling ``name`` holds V
        if i != last or leaf is None or leaf.dtype == "str":
            return None
        parent = prefix.rpartition(".")[0]
        vals = gather(leaf, rows).reshape(rows.shape[0], -1).astype(np.float64)  # [n, k]
        out = np.full(rows.shape[0], np.nan)
        found = np.zeros(rows.shape[0], dtype=bool)
        where = -1
        for j in range(vals.shape[1]):
            name_leaf = leaves.get(_join(_join(parent, "name"), str(j)))
            if name_leaf is None:
                break
            hit = (gather(name_leaf, rows) == step.select) & ~found
            if hit.any():
                out[hit] = vals[hit, j]
                found |= hit
                where = j if where in (-1, j) else -2
        if not found.any():
            return None
        if note:
            note(f"{prefix}[{where}]" if where >= 0 else f"{prefix}[by name]")
        return out
    leaf = leaves.get(prefix)
    if leaf is None or leaf.dtype == "str" or leaf.count != 1:
        return None
    if note:
        note(prefix)
    return gather(leaf, rows).astype(np.float64)


def on_layout(expr: Expr, layout: Layout, rows: np.ndarray, note: Note = None) -> np.ndarray | None:
    """``expr`` for every message of ``rows`` (``[n, L]``, one layout); None when a path
    it reads is not in the layout. ``note`` hears each resolved field in words."""
    if isinstance(expr, Path):
        return _path_layout(expr, layout, rows, note)
    if isinstance(expr, Const):
        return np.full(rows.shape[0], expr.value)
    if isinstance(expr, Abs | Neg):
        inner = on_layout(expr.arg, layout, rows, note)
        if inner is None:
            return None
        return np.abs(inner) if isinstance(expr, Abs) else -inner
    assert isinstance(expr, Product)
    out = np.ones(rows.shape[0])
    for f in expr.factors:
        v = on_layout(f, layout, rows, note)
        if v is None:
            return None
        out = out * v
    return out


def _path_object(path: Path, obj: object, note: Note) -> float | None:
    cur: object = obj
    parent: object = None
    done: list[str] = []
    for step in path.steps:
        try:
            if step.name is not None:
                parent, cur = cur, getattr(cur, step.name)
                done.append(step.name)
            elif step.index is not None:
                parent, cur = cur, cur[step.index]  # type: ignore[index]
                done.append(f"[{step.index}]")
            else:
                names = list(getattr(parent, "name", ()))
                j = names.index(step.select)
                parent, cur = cur, cur[j]  # type: ignore[index]
                done.append(f"[{j}]")
        except (AttributeError, IndexError, TypeError, ValueError, KeyError):
            return None
    try:
        value = float(cur)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return None
    if note:
        note(".".join(done).replace(".[", "["))
    return value


def on_object(expr: Expr, obj: object, note: Note = None) -> float | None:
    """``expr`` of one deserialised message; None when a path is not in it."""
    if isinstance(expr, Path):
        return _path_object(expr, obj, note)
    if isinstance(expr, Const):
        return expr.value
    if isinstance(expr, Abs | Neg):
        inner = on_object(expr.arg, obj, note)
        if inner is None:
            return None
        return abs(inner) if isinstance(expr, Abs) else -inner
    assert isinstance(expr, Product)
    out = 1.0
    for f in expr.factors:
        v = on_object(f, obj, note)
        if v is None:
            return None
        out *= v
    return out


__all__ += ["describe"]


def describe(expr: Expr) -> str:
    """An expression in its canonical words (paths as written, ``abs(...)``, ``a*b``)."""
    if isinstance(expr, Path):
        return _words(expr.steps)
    if isinstance(expr, Const):
        return f"{expr.value:g}"
    if isinstance(expr, Abs):
        return f"abs({describe(expr.arg)})"
    if isinstance(expr, Neg):
        return f"-{describe(expr.arg)}"
    assert isinstance(expr, Product)
    return "*".join(describe(f) for f in expr.factors)
