"""`compare`'s rows: AAPD with the tuned profile beside the paper's, and what each row needs."""

from __future__ import annotations

import pytest

from aapd_tools.model.detectors import DETECTORS
from aapd_tools.model.profiles import profile_config
from aapd_tools.reproduce.compare_tasks import FitJob, detector_key, fit_job
from aapd_tools.reproduce.experiments.detectors import (
    HEALTHY,
    LABELLED,
    NOTHING,
    ROWS,
    needs,
)


def test_the_rows_are_every_detector_and_the_tuned_aapd_twice():
    names = [r[0] for r in ROWS]
    assert len(set(names)) == len(names)
    assert set(DETECTORS) <= set(names)
    assert ("aapd-tuned", "aapd", "tuned", True) in ROWS
    assert ("aapd-tuned-o0", "aapd", "tuned", False) in ROWS
    assert names.index("aapd") < names.index("aapd-tuned") < names.index("zscore")


@pytest.fixture(scope="module")
def jobs():
    """Every row fitted on two short training runs (a tiny run, not a result)."""
    small = {"gbm": (("folds", 2), ("max_iter", 20)), "iforest": (("n_estimators", 20),)}
    out = {}
    for name, det, profile, fit in ROWS:
        job = FitJob(name, 3, 2, 300.0, small.get(det, ()), detector=det, profile=profile,
                     fit=fit)  # fmt: skip
        out[name] = fit_job(job)[0]
    return out


def test_the_tuned_rows_carry_the_tuned_config_and_their_order(jobs):
    tuned, tuned0, paper = jobs["aapd-tuned"], jobs["aapd-tuned-o0"], jobs["aapd"]
    assert tuned.config == profile_config("tuned") == tuned0.config
    assert paper.config == profile_config("paper") != tuned.config
    assert tuned.order == 1 and paper.order == 1 and tuned0.order == 0
    assert tuned0.repertoire_ is None and not tuned0.training_
    # the cache keys keep them apart (the description alone does not hold the config)
    keys = {detector_key(d) for d in (tuned, tuned0, paper)}
    assert len(keys) == 3


def test_what_each_row_needs_to_be_fitted(jobs):
    want = {"aapd": LABELLED, "aapd-tuned": LABELLED, "aapd-tuned-o0": NOTHING,
            "gbm": LABELLED, "zscore": HEALTHY, "iforest": HEALTHY, "crm": HEALTHY}  # fmt: skip
    assert {n: needs(d) for n, d in jobs.items()} == want
    from aapd_tools.model.detectors import ZScoreDetector

    assert needs(ZScoreDetector()) == NOTHING  # untrained: the modified z-score's 3.5


def test_compare_on_a_tiny_run_has_the_tuned_rows_and_the_needs(tmp_path):
    """`compare --quick` on one replicate per cell (450 s): every row scored in every
    cell, the needs in the per-cell table and as the README table's first row."""
    from aapd_tools.reproduce.run import reproduce

    res = reproduce(["compare"], out=tmp_path, quick=True, replicates=1, workers=1,
                    command="test")  # fmt: skip
    data = {s.name: s.data for s in res.sections}["compare"]
    names = [r[0] for r in ROWS]
    for cell, stats in data["cells"].items():
        assert set(stats) == set(names), cell
    assert data["needs"]["aapd-tuned-o0"] == NOTHING and data["needs"]["gbm"] == LABELLED
    lines = data["readme_table"].splitlines()
    assert lines[0] == "| scenario group | " + " | ".join(names) + " |"
    assert lines[2].startswith("| needs to be fitted | labelled faulty runs |")
    text = (tmp_path / "REPRODUCTION.md").read_text(encoding="utf-8")
    assert "| cell | channel | detector | needs |" in text
    assert "| H1-N10 | motor | aapd-tuned | labelled faulty runs |" in text
    assert "aapd-tuned-o0 {'order': 0}" in text
