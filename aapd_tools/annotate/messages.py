"""Detections timeline -> ``aapd_msgs/msg/Detection`` messages, one topic per robot.

One message per computation sample (the rows with ``computed``; every onset is one of
them) of each (robot, channel) of one run, on ``/<robot>/aapd/detection``
(`aapd_tools.rosio.well_known.DETECTION_SUFFIX`): ``channel`` (motor/sensor), ``detected``,
``onset``, ``x`` (population of the strongest antibody above F; NaN when none), ``d_est``
(the severity estimate, `aapd_tools.model.severity`; NaN when none) and
``diagnosis`` ("" when none), ``header.frame_id = "<robot>/base_footprint"`` (as the
simulator's per-robot topics). Stamps (log time = publish time = ``header.stamp``) are
``start_ns + t_ns``: the bag's own clock, so the detections line up with the recorded
topics in Foxglove. Messages are CDR (ROS 2), encoded in bulk from fixed layouts
(`aapd_tools.rosio.serde.compile_layout`, one layout per (channel, diagnosis) text).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pandas as pd

from aapd_tools.errors import OutputError
from aapd_tools.rosio.serde import compile_layout, msgdef
from aapd_tools.rosio.well_known import DETECTION_SUFFIX, TYPE_DETECTION, robot_topic

__all__ = ["DetectionBlock", "detection_blocks", "detection_schema", "pick_run"]


class DetectionBlock(NamedTuple):
    """Detection messages of one topic with one byte length.

    Attributes:
        topic: ``/<robot>/aapd/detection``.
        log_time: ``[n]`` int64 ns since the Unix epoch.
        data: ``[n, size]`` uint8 CDR messages.
    """

    topic: str
    log_time: np.ndarray
    data: np.ndarray


def detection_schema() -> str:
    """The ``ros2msg`` text of ``aapd_msgs/msg/Detection`` with its dependencies."""
    return msgdef(TYPE_DETECTION, "cdr")[0]


def pick_run(timeline: pd.DataFrame, run: str | None = None) -> pd.DataFrame:
    """The rows of one run of a detections table.

    Raises:
        OutputError: ``run`` is not in the table, or it holds several runs and no
            ``run`` was named.
    """
    runs = [str(r) for r in pd.unique(timeline["run"].astype(object))]
    if run is None:
        if len(runs) > 1:
            msg = f"the detections hold {len(runs)} runs; name one to annotate"
            raise OutputError(msg)
        return timeline
    if run not in runs:
        msg = f"run {run!r} is not in the detections (runs: {', '.join(runs) or 'none'})"
        raise OutputError(msg)
    return timeline[timeline["run"].astype(object) == run]


def detection_blocks(timeline: pd.DataFrame, start_ns: int) -> list[DetectionBlock]:
    """Encode the computation samples of a one-run detections table (module docstring).

    Args:
        timeline: detections rows of one run (`aapd_tools.model.timeline` columns).
        start_ns: the recording start (ns since the Unix epoch).

    Returns:
        Blocks in (robot, channel, diagnosis) order; each block's rows in time order.
    """
    rows = timeline[timeline["computed"].to_numpy(dtype=bool)]
    if rows.empty:
        return []
    robot = rows["robot"].to_numpy(dtype=object)
    channel = rows["channel"].to_numpy(dtype=object)
    diag = rows["diagnosis"].astype(object).to_numpy(dtype=object)
    diag = np.where(pd.isna(diag), "", diag).astype(str)
    t = rows["t_ns"].to_numpy(dtype=np.int64) + np.int64(start_ns)  # [n]
    detected = rows["detected"].to_numpy(dtype=bool)
    onset = rows["onset"].to_numpy(dtype=bool)
    x = rows["x"].to_numpy(dtype=np.float64, na_value=np.nan)
    if "d_est" in rows:
        d_est = rows["d_est"].to_numpy(dtype=np.float64, na_value=np.nan)
    else:  # another detector's table without a severity estimate
        d_est = np.full(len(rows), np.nan)
    key = pd.DataFrame({"r": robot, "c": channel, "d": diag})
    blocks = []
    for (r, c, d), idx in key.groupby(["r", "c", "d"], sort=True).indices.items():
        sel = idx[np.argsort(t[idx], kind="stable")]
        lay = compile_layout(
            TYPE_DETECTION,
            "cdr",
            {"header.frame_id": f"{r}/base_footprint", "channel": str(c), "diagnosis": str(d)},
        )
        values = {"detected": detected[sel], "onset": onset[sel], "x": x[sel], "d_est": d_est[sel]}
        data = lay.encode(sel.size, values, stamp_ns=t[sel])
        blocks.append(DetectionBlock(robot_topic(str(r), DETECTION_SUFFIX), t[sel], data))
    return blocks
