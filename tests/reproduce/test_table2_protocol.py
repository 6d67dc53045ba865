"""Table 2's offline protocol: Y_n leave-one-out from the order-(n−1) detections, and used."""

from __future__ import annotations

from pathlib import Path

import pytest

from aapd_tools.execute.cache import Cache
from aapd_tools.execute.executor import SerialExecutor
from aapd_tools.reproduce.context import Context
from aapd_tools.reproduce.experiments.single import table2_cells
from aapd_tools.reproduce.tasks import repertoire_digest


@pytest.fixture(scope="module")
def sensor_cell(tmp_path_factory):
    out: Path = tmp_path_factory.mktemp("t2")
    ctx = Context(
        SerialExecutor(), Cache(out / "cache"), out, replicates=3, duration_override_s=400.0
    )
    # R1's d_S drops 0.01 every second with probability 0.15: faulty from ≈ 130 s
    ov = {"degradation_prob": (0.15, 0.15)}
    cells = table2_cells(ctx, channels=("sensor",), ranges=(0.75,), overrides=ov)
    return cells[("sensor", 0.75)]


def _key(c: dict) -> tuple:
    return (c["run"], c["robot"], int(c["population_id"]), int(c["t_ns"]))


def test_y_n_is_leave_one_out_of_the_previous_order(sensor_cell) -> None:
    off = sensor_cell
    for order in (1, 2):
        cands = {_key(c) for res in off.results[order - 1] for c in res["candidates"]}
        assert cands, f"order {order - 1} detected nothing: the test needs detections"
        for run, y in off.loo[order].items():
            info = y.info["sensor"]
            assert run not in set(info["source_run"])  # leave-one-out
            assert y.size("sensor") > 0
            got = set(
                zip(
                    info["source_run"],
                    info["source_robot"],
                    info["population_id"].astype(int),
                    info["source_t_ns"].astype(int),
                    strict=True,
                )
            )
            assert got <= cands  # built from the order-(n−1) detections only


def test_each_order_runs_with_its_own_y(sensor_cell) -> None:
    off = sensor_cell
    for run in off.loo[1]:
        assert repertoire_digest(off.loo[1][run]) != repertoire_digest(off.loo[2][run])
    # the degrading robot R1 is detected at every order
    for order in (0, 1, 2):
        r1 = [o for res in off.results[order] for o in res["onsets"] if o["robot"] == "tb3_0"]
        assert r1 and all(o["tp"] for o in r1)
