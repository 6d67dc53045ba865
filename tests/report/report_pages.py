"""Detections files for the report.html tests: robots with awkward names, two detectors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from aapd_tools.model.timeline import write_timeline
from aapd_tools.report import synthetic_timeline

T = 1800  # 5 minutes at 6 Hz
#: A robot name that is markup: the page must show it as text, never run it.
EVIL = '</script><img src=x onerror="document.title=\'pwned\'">&amp;'
ROBOTS = ["tb3_0", "tb3_1", "tb3_2", "tb3_10", "tb3_9", EVIL]


def detections(
    seed: int, *, detector: str = "aapd", threshold: float = 0.6, runs: int = 2
) -> tuple[object, dict[str, str]]:
    """(timeline, metadata): robot 0 degrades 1 → 0.3, robot 3 has a false positive."""
    rng = np.random.default_rng(seed)
    n_rob = len(ROBOTS)
    d = rng.uniform(0.8, 1.0, (runs, n_rob, 1)).repeat(T, axis=2)
    d[:, 0] = np.linspace(1.0, 0.3, T)
    det = d < threshold
    det[:, 3, 900:1300] = True
    tl = synthetic_timeline(
        {"motor": det, "sensor": np.zeros_like(det)},
        d_l=d, d_r=np.ones_like(d), d_s=np.ones_like(d),
        first_computation=300, period=60, robots=ROBOTS,
        runs=[f"run-{i}" for i in range(runs)],
    )  # fmt: skip
    meta = {
        "aapd.order": "0",
        "aapd.seed": str(seed),
        "aapd.source": "sim",
        "aapd.scenario": json.dumps({"name": "single-degrading", "params": {}}),
        "aapd.config": json.dumps({"F": 1.0, "window_len": 300}),
        "aapd.config_hash": "0123456789ab",
        "aapd.detector": detector,
        "aapd.command": f"aapd detect in.parquet --out {detector}.parquet <&>",
        "aapd.detect_version": "9.9.9",
        "aapd.inputs": json.dumps(["in.parquet"]),
    }
    return tl, meta


def write(root: Path, name: str, seed: int, **kw) -> Path:
    """One detections file under ``root``."""
    tl, meta = detections(seed, **kw)
    return write_timeline(tl, root / f"{name}.parquet", meta=meta)


def page_data(html_text: str) -> dict:
    """The JSON document embedded in a report.html."""
    start = html_text.index('<script id="report-data" type="application/json">')
    start = html_text.index(">", start) + 1
    end = html_text.index("</script>", start)
    return json.loads(html_text[start:end])
