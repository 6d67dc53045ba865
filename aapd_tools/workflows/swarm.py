"""``aapd detect --as-swarm``: one robot, many runs, judged as one swarm.

A lab with one robot records many runs (other days, other clocks). AAPD needs a swarm:
the runs are the multiplicity. Each recording is read on its own (its ``t_ns`` counts
from its own start), its robot renamed after the recording's file stem (a recording of
several robots: ``<stem>.<robot>``), and the tables joined into one, aligned by time
since each start: run k's sample at t s sits beside every other run's at t s, as the
robots of one swarm recording do. The joined input is one run (`SWARM_RUN`); the model
config is the first input's (with the channel file's channels), every input's warnings
kept, each prefixed with its stem.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from aapd_tools.errors import ModelError
from aapd_tools.ingest.core import table_of
from aapd_tools.telemetry import is_extra, validate
from aapd_tools.workflows.inputs import InputRun

__all__ = ["SWARM_RUN", "check_swarm_inputs", "join_runs"]

#: The run name of a joined swarm.
SWARM_RUN = "swarm"


def check_swarm_inputs(inputs: Sequence[Path]) -> None:
    """At least two recordings, with different file stems (they name the members).

    Raises:
        ModelError: one line naming the problem.
    """
    if len(inputs) < 2:
        msg = (f"--as-swarm needs at least 2 recordings (the runs are the swarm), "
               f"got {len(inputs)}")  # fmt: skip
        raise ModelError(msg)
    stems = [p.stem if p.is_file() else p.name for p in inputs]
    seen: dict[str, Path] = {}
    for stem, p in zip(stems, inputs, strict=True):
        if stem in seen:
            msg = (f"--as-swarm: {seen[stem]} and {p} have the same stem {stem!r} "
                   "(each recording names one member of the swarm)")  # fmt: skip
            raise ModelError(msg)
        seen[stem] = p


def join_runs(items: Sequence[InputRun]) -> InputRun:
    """The runs' tables as one swarm (module docstring)."""
    frames: list[pd.DataFrame] = []
    extra: list[str] = []
    warnings: list[str] = []
    for item in items:
        t = item.table
        robots = sorted(str(r) for r in t["robot"].cat.remove_unused_categories().cat.categories)
        names = {r: item.run if len(robots) == 1 else f"{item.run}.{r}" for r in robots}
        df = pd.DataFrame({c: t[c].to_numpy() for c in t.columns if c not in ("robot", "state")})
        df["robot"] = t["robot"].astype(str).map(names).to_numpy(dtype=object)
        state = t["state"].astype(object).to_numpy()
        df["state"] = np.where(pd.isna(state), None, state)
        frames.append(df)
        extra.extend(c for c in t.columns if is_extra(c) and c not in extra)
        warnings.extend(f"{item.run}: {w}" for w in item.warnings)
    table = table_of(frames, extra)
    validate(table)
    meta = dict(items[0].meta)
    meta["aapd.source"] = ", ".join(item.run for item in items)
    return InputRun(SWARM_RUN, table, items[0].config, meta, warnings)
