"""Seeded runs the detector tests share: training runs and evaluation replicates (module scope)."""

from __future__ import annotations

import functools

import pytest

from aapd_tools import sim
from aapd_tools.model.detectors import TrainingRun

#: Training seeds and evaluation seeds never overlap (as in `aapd reproduce compare`;
#: test_peer_floors.py checks the streams): (scenario, seed, replicates) of each set.
TRAINING = ("training", 9_100, 4)
EVALUATION = (("complete-failure", 31, 2),)


@pytest.fixture(scope="session", autouse=True)
def _one_openmp_thread():
    """Fit the small test models on one OpenMP thread: on a shared 2-core machine the
    boosting's parallel split search spun ~35 ms per split (its data are ~10³ blocks);
    the fixture's gbm fit took 24 s of CPU on two threads, 2.4 s on one. (threadpoolctl
    limits loaded libraries only, hence the import first.)"""
    import sklearn.ensemble  # noqa: F401  (loads scikit-learn's OpenMP runtime)
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="openmp"):
        yield


@functools.cache
def tables(scenario: str, seed: int, replicates: int, **overrides: str) -> tuple:
    res = sim.simulate(scenario, seed=seed, replicates=replicates, overrides=overrides)
    return tuple(r.telemetry for r in res)


@pytest.fixture(scope="session")
def seed_sets() -> dict:
    """The training and evaluation seed sets the fixtures below draw."""
    return {"training": TRAINING, "evaluation": EVALUATION}


@pytest.fixture(scope="session")
def training_runs() -> list[TrainingRun]:
    """Four 400 s training runs (the paper's training scenario, N = 10)."""
    ts = tables(*TRAINING, duration_s="400")
    return [TrainingRun(f"train/r{k}", t) for k, t in enumerate(ts)]


@pytest.fixture(scope="session")
def h1_tables() -> tuple:
    """Two 400 s replicates of H1 (R1's motors dead from t = 0) at N = 10."""
    return tables(*EVALUATION[0], fault="H1", duration_s="400")


@pytest.fixture(scope="session")
def fitted(training_runs):
    """Every peer fitted once on the training runs (small forests and boosting)."""
    from aapd_tools.model.detectors import make_detector

    small = {"iforest": {"n_estimators": 50}, "gbm": {"max_iter": 60, "folds": 2}}
    out = {}
    for name in ("zscore", "iforest", "crm", "gbm"):
        out[name] = make_detector(name, small.get(name)).fit(training_runs)
    return out
