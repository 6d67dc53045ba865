"""``aapd demo``'s job: the README's main job on an embedded default, into one folder.

`run_demo` does, in one output folder (written atomically, refused when it exists
unless ``force``):

1. simulate the ``single-degrading`` scenario (robot tb3_0's motors wear out; the
   paper's Table 2 set-up) for ``robots`` robots and ``duration_s`` seconds;
2. write it as ``demo.mcap`` (ROS 2 MCAP, what a user's recording would be);
3. ingest that bag (`aapd_tools.ingest.ingest`) into ``telemetry.parquet``;
4. train Y_1 (``Y1.parquet``): run order 0 on ``train_replicates`` replicates of the
   ``training`` scenario (separate seeds from the demo run: ``train_seed``) and build
   the repertoire from every population above F
   (`aapd_tools.model.training.train_repertoire`);
5. detect on the ingested table with order 0 (Y empty) and order 1 (Y_1):
   ``detections-order0.parquet``, ``detections-order1.parquet``;
6. write the report (`aapd_tools.report.write_report`): ``report.md``, ``report.html``,
   ``metrics.json`` and the figures, in the folder itself.

Choices: the defaults (N = 10, 900 s, 4 training replicates) are the paper's swarm and
run length with the fewest training replicates that give Y_1 a few hundred paratopes
(docs/decisions.md, "Demo defaults"). The demo is deterministic: the same `DemoConfig`
gives the same detections and metrics (every random draw comes from the simulator's
per-replicate seeded generators).
"""

from __future__ import annotations

import json
import shutil
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, NamedTuple

import pandas as pd

from aapd_tools.atomic import atomic_dir, check_outputs, os_error_text
from aapd_tools.errors import ConfigError, OutputError
from aapd_tools.model.config import ModelConfig
from aapd_tools.model.detect import run_detection
from aapd_tools.model.metrics import compute_metrics, jsonable
from aapd_tools.model.repertoire import Repertoire
from aapd_tools.model.timeline import write_timeline
from aapd_tools.model.training import train_repertoire
from aapd_tools.warnlog import LEGACY_KEYS, META_KEY, WarningLog

__all__ = ["DEFAULT_OUT", "DEMO_STEPS", "DemoConfig", "DemoResult", "robot_table", "run_demo"]

#: Where ``aapd demo`` writes by default: under ``out/``, the folder the README's commands
#: write to (ignored by git); made when missing.
DEFAULT_OUT = Path("out") / "demo"

#: The steps `run_demo` reports to its ``on_step`` callback, in order.
DEMO_STEPS = (
    "simulate",
    "write bag",
    "ingest",
    "train Y_1",
    "detect order 0",
    "detect order 1",
    "report",
)

RUN = "demo"


@dataclass(frozen=True)
class DemoConfig:
    """Parameters of the demo (defaults: the embedded default run).

    Attributes:
        robots: swarm size N (≥ 3: the model needs others to compare with).
        duration_s: simulated seconds of the demo run and of each training run
            (≥ 100 s: the first computation happens at 50 s).
        train_replicates: training replicates for Y_1 (≥ 1).
        seed: seed of the demo run.
        train_seed: seed of the training runs (differs from ``seed``, so Y_1 never
            saw the demo run).
        scenario: scenario of the demo run.
        train_scenario: scenario of the training runs.
        d0: degradation threshold of the metrics.
    """

    robots: int = 10
    duration_s: float = 900.0
    train_replicates: int = 4
    seed: int = 1
    train_seed: int = 1001
    scenario: str = "single-degrading"
    train_scenario: str = "training"
    d0: float = 0.75

    def __post_init__(self) -> None:
        if not isinstance(self.robots, int) or isinstance(self.robots, bool) or self.robots < 3:
            msg = f"demo robots must be an integer ≥ 3, got {self.robots!r}"
            raise ConfigError(msg)
        if not isinstance(self.duration_s, int | float) or not self.duration_s >= 100:
            msg = f"demo duration_s must be ≥ 100 s, got {self.duration_s!r}"
            raise ConfigError(msg)
        if not isinstance(self.train_replicates, int) or self.train_replicates < 1:
            msg = f"demo train_replicates must be an integer ≥ 1, got {self.train_replicates!r}"
            raise ConfigError(msg)
        for name in ("seed", "train_seed"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 0:
                msg = f"demo {name} must be an integer ≥ 0, got {value!r}"
                raise ConfigError(msg)
        if self.seed == self.train_seed:
            msg = "demo seed and train_seed must differ (Y_1 must not see the demo run)"
            raise ConfigError(msg)
        if not 0.0 <= float(self.d0) <= 1.0:
            msg = f"demo d0 must be in [0, 1], got {self.d0!r}"
            raise ConfigError(msg)


class DemoResult(NamedTuple):
    """What `run_demo` produced.

    Attributes:
        out: the output folder.
        files: names of the files in it.
        robots: the per-robot table (`robot_table`).
        summary: ``{order: {channel: {psi_t, psi_f, delta_tp, delta_all, tp_onsets,
            fp_onsets}}}`` for orders 0 and 1 (medians as in ``metrics.json``).
        repertoire_sizes: ŷ per channel of Y_1.
        timings_s: seconds per step (`DEMO_STEPS`) and ``total``.
        config: the `DemoConfig` as a dict.
        warnings: what ingest and the model reported (none on the embedded default).
    """

    out: Path
    files: list[str]
    robots: pd.DataFrame
    summary: dict[int, dict[str, dict[str, Any]]]
    repertoire_sizes: dict[str, int]
    timings_s: dict[str, float]
    config: dict[str, Any]
    warnings: tuple[str, ...] = ()

    def to_json(self) -> dict[str, Any]:
        """The ``--json`` object: where, what, per-order summaries, the robot rows."""
        return jsonable(
            {
                "out": str(self.out),
                "files": self.files,
                "summary": {f"order{k}": v for k, v in self.summary.items()},
                "repertoire_sizes": self.repertoire_sizes,
                "robots": self.robots.to_dict(orient="records"),
                "timings_s": self.timings_s,
                "config": self.config,
                "warnings": list(self.warnings),
            }
        )


_SUMMARY_KEYS = ("psi_t", "psi_f", "delta_tp", "delta_all", "tp_onsets", "fp_onsets")


def robot_table(timelines: dict[int, pd.DataFrame], d0: float = 0.75) -> pd.DataFrame:
    """Per robot and channel, both orders side by side.

    Columns: ``robot``, ``channel``, ``min_d_true`` (lowest ground-truth d_true over
    the counted time), and per order k: ``psi_t_k``, ``psi_f_k``, ``onsets_k``,
    ``first_onset_s_k`` (time of the first onset), ``delta_k`` (d_true there),
    ``diagnosis_k`` (diagnosis at the first onset; "" when none).
    """
    merged: pd.DataFrame | None = None
    for order, tl in sorted(timelines.items()):
        m = compute_metrics(tl, d0=d0)
        rows = m.rows[["robot", "channel", "min_d_true", "psi_t", "psi_f", "onsets"]].copy()
        rows["robot"] = rows["robot"].astype(object)
        rows["channel"] = rows["channel"].astype(object)
        first = m.onsets.sort_values("t_ns", kind="stable").groupby(
            [m.onsets["robot"].astype(object), m.onsets["channel"].astype(object)],
            sort=False,
        )
        firsts = first.head(1)
        extra = pd.DataFrame(
            {
                "robot": firsts["robot"].astype(object).to_numpy(),
                "channel": firsts["channel"].astype(object).to_numpy(),
                "first_onset_s": firsts["t_s"].to_numpy(dtype=float),
                "delta": firsts["delta"].to_numpy(dtype=float),
                "diagnosis": firsts["diagnosis"].astype(object).fillna("").to_numpy(),
            }
        )
        rows = rows.merge(extra, on=["robot", "channel"], how="left")
        rows["diagnosis"] = rows["diagnosis"].astype(object).where(rows["diagnosis"].notna(), "")
        rows = rows.rename(
            columns={c: f"{c}_{order}" for c in rows.columns if c not in ("robot", "channel")}
        )
        if merged is None:
            merged = rows.rename(columns={f"min_d_true_{order}": "min_d_true"})
        else:
            merged = merged.merge(rows.drop(columns=[f"min_d_true_{order}"]), how="outer",
                                  on=["robot", "channel"])  # fmt: skip
    if merged is None:
        return pd.DataFrame()
    return merged.sort_values(["channel", "robot"], kind="stable").reset_index(drop=True)


def _summary(timeline: pd.DataFrame, d0: float) -> dict[str, dict[str, Any]]:
    s = compute_metrics(timeline, d0=d0).summary
    return {ch: {k: v.get(k) for k in _SUMMARY_KEYS} for ch, v in s.items()}


def _train(cfg: DemoConfig, model: ModelConfig) -> Repertoire:
    from aapd_tools.sim import simulate

    train = simulate(
        cfg.train_scenario,
        seed=cfg.train_seed,
        replicates=cfg.train_replicates,
        robots=cfg.robots,
        duration_s=float(cfg.duration_s),
    )
    runs = [(f"train-{i}", res.telemetry, model) for i, res in enumerate(train)]
    return train_repertoire(runs, d0=cfg.d0)


def _detections_meta(
    meta: dict[str, str], model: ModelConfig, order: int, y: Repertoire | None
) -> dict[str, str]:
    out = {k: v for k, v in meta.items() if k not in (META_KEY, *LEGACY_KEYS)}
    out["aapd.config"] = model.to_json()
    out["aapd.order"] = str(order)
    out["aapd.repertoire"] = json.dumps(y.provenance(), sort_keys=True) if y else ""
    return out


def run_demo(
    out: Path | str = DEFAULT_OUT,
    *,
    config: DemoConfig | None = None,
    force: bool = False,
    on_step: Callable[[str, int], None] | None = None,
    log: WarningLog | None = None,
) -> DemoResult:
    """Run the demo into ``out`` (module docstring).

    Args:
        out: the output folder (must not exist unless ``force``).
        config: demo parameters (default: the embedded default).
        force: replace an existing folder.
        on_step: called with (step name, index) as each of `DEMO_STEPS` starts.
        log: collects the warnings of ingest and the model (a new one when None).

    Returns:
        The `DemoResult`.

    Raises:
        OutputError: ``out`` exists (without ``force``) or cannot be written.
        ConfigError: bad demo parameters.
    """
    from aapd_tools.ingest import ingest
    from aapd_tools.report import write_report
    from aapd_tools.rosio.write import write_bag
    from aapd_tools.sim import simulate

    cfg = config or DemoConfig()
    out = Path(out)
    if out == DEFAULT_OUT and not out.parent.is_dir():
        check_outputs({"--out": out.parent}, folders=["--out"])
        try:
            out.parent.mkdir()
        except OSError as err:
            msg = f"{out.parent} not made: {os_error_text(err)}"
            raise OutputError(msg) from None
    check_outputs({"--out": out}, force=force, folders=["--out"])
    log = log if log is not None else WarningLog()
    model = ModelConfig()
    timings: dict[str, float] = {}
    t_all = time.perf_counter()
    clock = [t_all]

    def step(i: int) -> None:
        now = time.perf_counter()
        if i > 0:
            timings[DEMO_STEPS[i - 1]] = now - clock[0]
        clock[0] = now
        if on_step is not None:
            on_step(DEMO_STEPS[i], i)

    with atomic_dir(out, force=force) as tmp, log.capture():
        step(0)
        sim = simulate(
            cfg.scenario, seed=cfg.seed, robots=cfg.robots, duration_s=float(cfg.duration_s)
        )[0]
        step(1)
        bag = write_bag(sim.telemetry, sim.events, tmp / "demo.mcap", fmt="mcap",
                        meta=sim.parquet_meta())  # fmt: skip
        step(2)
        ingested = ingest([bag])
        log.extend(ingested.report.warnings)
        from aapd_tools.telemetry import write_table

        write_table(ingested.telemetry, tmp / "telemetry.parquet", meta=ingested.meta)
        step(3)
        y1 = _train(cfg, model)
        y1.save(tmp / "Y1.parquet")
        timelines: dict[int, pd.DataFrame] = {}
        paths = []
        for order, y in ((0, None), (1, y1)):
            step(4 + order)
            tl = run_detection(ingested.telemetry, model, repertoire=y, run=RUN).timeline
            timelines[order] = tl
            path = tmp / f"detections-order{order}.parquet"
            write_timeline(tl, path, meta=_detections_meta(ingested.meta, model, order, y))
            paths.append(path)
        step(6)
        report_dir = tmp / "report"
        write_report(paths, report_dir, d0=cfg.d0)
        for item in sorted(report_dir.iterdir()):
            shutil.move(str(item), str(tmp / item.name))
        report_dir.rmdir()
        files = sorted(p.name for p in tmp.iterdir())
        timings[DEMO_STEPS[-1]] = time.perf_counter() - clock[0]
    timings["total"] = time.perf_counter() - t_all
    summary = {k: _summary(tl, cfg.d0) for k, tl in timelines.items()}
    sizes = {ch: y1.size(ch) for ch in y1.channels}
    return DemoResult(
        out, files, robot_table(timelines, cfg.d0), summary, sizes, timings, asdict(cfg),
        tuple(log.lines),
    )  # fmt: skip
