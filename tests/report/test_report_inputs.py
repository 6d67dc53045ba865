"""Scenario metadata parsing and labels of detections files."""

from __future__ import annotations

import json

import numpy as np

from aapd_tools.model.timeline import write_timeline
from aapd_tools.report import load_detections, scenario_info
from aapd_tools.report.inputs import order_name


def test_scenario_info_shapes():
    def meta(doc):
        return {"aapd.scenario": json.dumps(doc)}

    assert scenario_info({}) == ("", {})
    assert scenario_info(meta("sudden")) == ("sudden", {})
    name, params = scenario_info(
        meta(
            {
                "name": "swarm-size",
                "params": {"robots": 5, "noise": {"mode": "sample"}},
                "seed": 3,
                "replicate": 1,
            }
        )
    )
    assert name == "swarm-size" and params == {"robots": 5, "noise.mode": "sample"}
    assert scenario_info(meta({"scenario": "training", "healthy_range": 0.85})) == (
        "training",
        {"healthy_range": 0.85},
    )
    assert scenario_info({"aapd.scenario": "{bad json"}) == ("{bad json", {})


def test_labels_name_only_the_parameters_that_vary(tmp_path):
    from aapd_tools.report import synthetic_timeline

    tl = synthetic_timeline({"motor": np.zeros((1, 1, 30), bool)})
    paths = []
    for i, (h, ch) in enumerate([(0.75, "motor"), (0.85, "motor"), (0.85, "sensor")]):
        meta = {
            "aapd.order": str(i % 2),
            "aapd.scenario": json.dumps(
                {
                    "name": "single-degrading",
                    "params": {"healthy_range": h, "channel": ch, "robots": 10},
                }
            ),
        }
        paths.append(write_timeline(tl, tmp_path / f"d{i}.parquet", meta=meta))
    ins = load_detections(paths)
    assert [i.label for i in ins] == [
        "single-degrading channel=motor healthy_range=0.75",
        "single-degrading channel=motor healthy_range=0.85",
        "single-degrading channel=sensor healthy_range=0.85",
    ]
    assert [i.title for i in ins] == [
        "single-degrading 0.75 < d < 1",
        "single-degrading 0.85 < d < 1",
        "single-degrading 0.85 < d < 1",
    ]
    assert [i.order for i in ins] == [0, 1, 0]
    assert order_name(None) == "Y_?" and order_name(2) == "Y_2"
