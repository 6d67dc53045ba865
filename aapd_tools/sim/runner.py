"""`simulate`: resolve a scenario, step its replicates in batches, build the tables."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Any

from aapd_tools.sim.engine import PolicyFactory, run_batch
from aapd_tools.sim.result import SimResult, events_frame, telemetry_frame
from aapd_tools.sim.scenario import Scenario, ScenarioError, get_scenario
from aapd_tools.version import __version__

__all__ = ["BATCH_SIZE", "iter_simulate", "resolve", "simulate"]

#: Replicates stepped together at most (bounds memory: ~11 MB per replicate of 900 s, N=20).
BATCH_SIZE = 10


def resolve(
    scenario: str | Scenario,
    *,
    robots: int | None = None,
    duration_s: float | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> Scenario:
    """The scenario with ``--set`` overrides, then ``robots`` / ``duration_s`` applied.

    Raises:
        ScenarioError: unknown scenario or key, or an invalid value.
    """
    sc = get_scenario(scenario, overrides)
    extra: dict[str, Any] = {}
    if robots is not None:
        extra["robots"] = robots
        if sc.n_degrading is not None and sc.n_degrading > robots:
            extra["n_degrading"] = robots
        for name in ("fault_robots", "sudden_robots"):
            if getattr(sc, name) > robots:
                extra[name] = robots
    if duration_s is not None:
        extra["duration_s"] = duration_s
    return sc.with_overrides(extra)


def iter_simulate(
    scenario: str | Scenario,
    *,
    seed: int = 0,
    replicates: int = 1,
    robots: int | None = None,
    duration_s: float | None = None,
    overrides: Mapping[str, Any] | None = None,
    policy_factory: PolicyFactory | None = None,
    first_replicate: int = 0,
    batch_size: int = BATCH_SIZE,
    engine: str = "numba",
) -> Iterator[SimResult]:
    """Like `simulate`, but yield each replicate's result as its batch finishes."""
    sc = resolve(scenario, robots=robots, duration_s=duration_s, overrides=overrides)
    if not isinstance(replicates, int) or replicates < 1:
        msg = f"replicates must be an integer ≥ 1, got {replicates!r}"
        raise ScenarioError(msg)
    if batch_size < 1:
        msg = f"batch_size must be ≥ 1, got {batch_size}"
        raise ScenarioError(msg)
    params = sc.to_dict()
    ks = list(range(first_replicate, first_replicate + replicates))
    for b in range(0, len(ks), batch_size):
        chunk = ks[b : b + batch_size]
        policies = None
        if policy_factory is not None:
            policies = [policy_factory(sc, k) for k in chunk]
        batch = run_batch(sc, [(seed, k) for k in chunk], policies=policies, engine=engine)
        for r, k in enumerate(chunk):
            meta = {
                "scenario": sc.name,
                "params": params,
                "seed": int(seed),
                "replicate": int(k),
                "aapd_version": __version__,
            }
            yield SimResult(
                telemetry=telemetry_frame(batch.rec, r),
                events=events_frame(batch.events[r]),
                meta=meta,
            )


def simulate(
    scenario: str | Scenario,
    *,
    seed: int = 0,
    replicates: int = 1,
    robots: int | None = None,
    duration_s: float | None = None,
    overrides: Mapping[str, Any] | None = None,
    policy_factory: PolicyFactory | None = None,
    first_replicate: int = 0,
    batch_size: int = BATCH_SIZE,
    engine: str = "numba",
) -> list[SimResult]:
    """Simulate replicates of a scenario, stepping up to ``batch_size`` together.

    Args:
        scenario: a name in `aapd_tools.sim.SCENARIOS` or a `Scenario`.
        seed: run seed; replicate k draws from ``SeedSequence(seed, spawn_key=(k,))``
            (plus the scenario's ``seed_offset``), so its result does not depend on
            ``replicates`` or ``batch_size``.
        replicates: number of replicates R ≥ 1.
        robots: swarm size N (overrides the scenario; counts of degrading, failing
            and suddenly dropping robots are capped at N).
        duration_s: simulated seconds (overrides the scenario).
        overrides: ``--set`` key/value pairs (strings parsed to the field types).
        policy_factory: ``(scenario, replicate index) -> MaintenancePolicy``; default
            the scenario's built-in ``maintenance``.
        first_replicate: index of the first replicate (to run k = a … a + R − 1).
        batch_size: replicates stepped together at most.
        engine: ``numba`` (compiled step, default) or ``numpy`` (the whole-array
            reference step; same results to rounding, ~10× slower).

    Returns:
        One `SimResult` per replicate, in replicate order.

    Raises:
        ScenarioError: unknown scenario or key, invalid values (N < 1, duration ≤ 0).
    """
    return list(
        iter_simulate(
            scenario,
            seed=seed,
            replicates=replicates,
            robots=robots,
            duration_s=duration_s,
            overrides=overrides,
            policy_factory=policy_factory,
            first_replicate=first_replicate,
            batch_size=batch_size,
            engine=engine,
        )
    )
