"""Read detections files for a report: the timeline, its metadata, order and scenario label.

Each file is one model order over one or more runs (``aapd detect`` writes one file per
invocation); a detections dataset folder (``aapd detect DIR_OR_GLOB... --out DET_DIR``,
`aapd_tools.model.dataset`) counts as one such file: its runs joined, its metadata what
every run's partition agrees on, plus every run's warnings (`aapd_tools.warnlog`). What
the report groups by comes from the file's Parquet metadata: ``aapd.order`` (the model
order, ``Y_0``/``Y_1``/``Y_2``) and ``aapd.scenario`` (the simulator's scenario JSON).
The scenario label is the scenario name plus the parameters whose values differ between
the files read together (so ``healthy_range`` separates the Table 2 columns while
parameters shared by all files stay out of the way); seeds, replicate indices and
versions never enter the label (a choice: they vary per replicate, not per experiment
cell).
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import pandas as pd

from aapd_tools.errors import ReportError
from aapd_tools.model.dataset import is_dataset, read_dataset
from aapd_tools.model.timeline import read_timeline
from aapd_tools.warnlog import WarningLog, from_meta

__all__ = ["DetectionsInput", "load_detections", "order_name", "scenario_info"]

#: Scenario keys that identify a replicate, not an experiment cell.
_NOT_A_CELL = {"seed", "seeds", "replicate", "replicates", "index", "version", "aapd_version"}


@dataclass(frozen=True)
class DetectionsInput:
    """One detections file read for a report.

    Attributes:
        path: the file.
        name: a short unique name (the file stem, disambiguated if needed).
        timeline: the detections table.
        meta: its ``aapd.*`` Parquet metadata (strings).
        order: model order from ``aapd.order`` (None when absent).
        scenario: scenario name from ``aapd.scenario`` ("" when absent).
        params: the scenario parameters, flattened (``a.b`` for nested keys).
        label: the scenario label the report groups by (set by `load_detections`).
        title: the label for tables and figures: without ``channel=`` (shown apart) and
            with ``healthy_range=h`` written as the paper's ``h < d < 1``.
        shown: how the report names the file ("" = the path as given).
    """

    path: Path
    name: str
    timeline: pd.DataFrame
    meta: dict[str, str]
    order: int | None
    scenario: str
    params: dict[str, Any]
    label: str = ""
    title: str = ""
    shown: str = ""

    @property
    def runs(self) -> list[str]:
        """Run names in the file, in table order."""
        return list(pd.unique(self.timeline["run"].astype(object)))


def order_name(order: int | None) -> str:
    """``Y_0``, ``Y_1``... as the paper names model orders (``Y_?`` when unknown)."""
    return "Y_?" if order is None else f"Y_{order}"


def _flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, f"{key}."))
        elif isinstance(v, list):
            out[key] = json.dumps(v)
        else:
            out[key] = v
    return out


def scenario_info(meta: dict[str, str]) -> tuple[str, dict[str, Any]]:
    """(scenario name, flattened parameters) from ``aapd.scenario`` metadata.

    Accepts ``{"name": ..., "params": {...}}``, ``{"scenario": ..., ...}`` or a flat dict;
    a plain JSON string is the name. Unreadable JSON gives the raw text as the name.
    """
    raw = meta.get("aapd.scenario", "")
    if not raw:
        return "", {}
    try:
        doc = json.loads(raw)
    except json.JSONDecodeError:
        return raw, {}
    if isinstance(doc, str):
        return doc, {}
    if not isinstance(doc, dict):
        return str(doc), {}
    name = doc.get("name", doc.get("scenario", ""))
    if isinstance(name, dict):  # {"scenario": {"name": ..., ...}}
        doc = name
        name = doc.get("name", "")
    params: dict[str, Any] = {}
    for key in ("params", "parameters", "overrides"):
        if isinstance(doc.get(key), dict):
            params.update(_flatten(doc[key]))
    rest = {
        k: v
        for k, v in doc.items()
        if k not in {"name", "scenario", "params", "parameters", "overrides"}
    }
    params.update({k: v for k, v in _flatten(rest).items() if k not in params})
    params = {k: v for k, v in params.items() if k.split(".")[-1] not in _NOT_A_CELL}
    return str(name), params


def _order(meta: dict[str, str]) -> int | None:
    raw = meta.get("aapd.order", "").strip().strip('"')
    try:
        return int(raw)
    except ValueError:
        return None


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def _pretty(key: str, value: Any) -> str:
    if key.split(".")[-1] == "healthy_range":
        try:
            lo = json.loads(value) if isinstance(value, str) else value
        except json.JSONDecodeError:
            lo = value
        if isinstance(lo, list) and len(lo) == 2:
            return f"{_fmt(lo[0])} < d < {_fmt(lo[1])}"
        return f"{_fmt(lo)} < d < 1"
    return f"{key}={_fmt(value)}"


def _labels(inputs: Sequence[DetectionsInput]) -> list[tuple[str, str]]:
    keys = sorted({k for i in inputs for k in i.params})
    varying = [k for k in keys if len({_fmt(i.params.get(k)) for i in inputs}) > 1]
    labels = []
    for i in inputs:
        name = i.scenario or "unnamed"
        here = [k for k in varying if k in i.params]
        label = " ".join([name, *(f"{k}={_fmt(i.params[k])}" for k in here)])
        shown = [_pretty(k, i.params[k]) for k in here if k.split(".")[-1] != "channel"]
        title = " ".join([i.scenario, *shown]).strip()
        labels.append((label, title))
    return labels


def _read(path: Path) -> tuple[pd.DataFrame, dict[str, str]]:
    """A detections file, or a dataset folder as one file (module docstring)."""
    if not path.is_dir():
        return read_timeline(path)
    if not is_dataset(path):
        msg = f"{path}: is a folder without run=<name> partitions, not detections"
        raise ReportError(msg)
    df, metas, _ = read_dataset(path)
    first = metas[0]
    meta = {k: v for k, v in first.items() if all(m.get(k) == v for m in metas)}
    said = WarningLog()  # every run's warnings (each line names its run), not only shared
    for m in metas:
        said.extend(from_meta(m))
    return df, meta | said.meta()


def load_detections(paths: Iterable[Path | str]) -> list[DetectionsInput]:
    """Read detections files and label them by scenario.

    Raises:
        ReportError: no files, or a file that does not exist.
        TelemetryError: a file that is not a detections table.
    """
    files = [Path(p) for p in paths]
    if not files:
        msg = "no detections files given"
        raise ReportError(msg)
    inputs: list[DetectionsInput] = []
    seen: dict[str, int] = {}
    for path in files:
        if not path.exists():
            msg = f"{path}: no such file"
            raise ReportError(msg)
        df, meta = _read(path)
        name = path.stem
        if name in seen:
            seen[name] += 1
            name = f"{name}-{seen[name]}"
        else:
            seen[name] = 0
        scen, params = scenario_info(meta)
        inputs.append(DetectionsInput(path, name, df, meta, _order(meta), scen, params))
    return [
        replace(i, label=lab, title=title)
        for i, (lab, title) in zip(inputs, _labels(inputs), strict=True)
    ]
