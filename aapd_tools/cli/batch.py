"""What ``aapd detect`` adds for many recordings and for golden files (not a command).

Exit status of ``aapd detect``: 0 all well; 1 the work ran but something is wrong with
its result (an input failed and was skipped, or ``--golden`` found drift); 2 nothing
ran (a usage error, an output that exists, a bad config, repertoire or golden file).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, NamedTuple

import typer

from aapd_tools.cli.common import bar, err_console, fail, out_console, print_json, print_warning

__all__ = [
    "GoldenOptions",
    "Parallel",
    "detect_many_command",
    "exit_on_drift",
    "finish_golden",
    "golden_of_file",
    "ingest_many_command",
    "wants_dataset",
]


def _skipped(run: dict[str, Any]) -> None:
    """``warning: skipped INPUT: why`` (the input named once)."""
    why = str(run["error"])
    print_warning(
        f"skipped {why}" if why.startswith(run["input"]) else f"skipped {run['input']}: {why}"
    )


def wants_dataset(out: Path) -> bool:
    """``--out`` names a dataset folder: a folder, or a new path not ending ``.parquet``."""
    return out.is_dir() or (not out.exists() and out.suffix.lower() != ".parquet")


class Parallel(NamedTuple):
    """``--workers``, ``--executor``, ``--scheduler``."""

    workers: int | None
    executor: str | None
    scheduler: str | None

    def refuse(self, what: str) -> None:
        """Refuse them where there is nothing to run in parallel."""
        if any(v is not None for v in self):
            raise fail(f"--workers, --executor and --scheduler need {what}")


class GoldenOptions(NamedTuple):
    """``--golden``, ``--write-golden``, ``--golden-tolerance``."""

    golden: Path | None
    write: Path | None
    tolerance: float

    def prepare(self, force: bool) -> Any:
        """Check both files before any work; the golden file read (or None)."""
        from aapd_tools.atomic import check_writable
        from aapd_tools.workflows.golden import load_golden

        if self.write is not None:
            check_writable(self.write, force=force)
        return load_golden(self.golden) if self.golden is not None else None


def finish_golden(
    runs: dict[str, Any], settings: dict[str, Any], opts: GoldenOptions, loaded: Any, *,
    force: bool, json_out: bool, failed: dict[str, str] | None = None,
) -> dict[str, Any]:  # fmt: skip
    """Compare with and/or write the golden file; print what moved; the JSON part."""
    from aapd_tools.cli.tables import drift_table
    from aapd_tools.workflows import golden as g

    part: dict[str, Any] = {}
    if loaded is not None:
        drift = g.compare_runs(runs, loaded.runs, tolerance=opts.tolerance, failed=failed)
        notes = g.setting_notes(settings, loaded.settings)
        part = {"file": str(opts.golden), "passed": not drift, "tolerance": opts.tolerance,
                "drift": g.drift_rows(drift), "notes": notes}  # fmt: skip
        if not json_out:
            for line in notes:
                print_warning(line)
            if drift:
                out_console.print(drift_table(drift))
            moved = len({d.run for d in drift})
            verdict = f"{len(drift)} differences in {moved} runs" if drift else "no drift"
            err_console.print(f"golden {opts.golden}: {verdict} ({len(loaded.runs)} runs)")
    if opts.write is not None:
        g.write_golden(opts.write, runs, settings, force=force)
        part["written"] = str(opts.write)
        if not json_out:
            err_console.print(f"wrote golden {opts.write} ({len(runs)} runs)")
    return {"golden": part} if (opts.golden or opts.write) else {}


def golden_of_file(
    res: Any, opts: GoldenOptions, loaded: Any, *, force: bool, json_out: bool
) -> dict[str, Any]:
    """`finish_golden` for one detections file (``aapd detect ... --out FILE.parquet``)."""
    if opts.golden is None and opts.write is None:
        return {}
    from aapd_tools.workflows.golden import records, settings_of

    return finish_golden(records(res.timeline), settings_of(res.meta), opts, loaded,
                         force=force, json_out=json_out)  # fmt: skip


def detect_many_command(
    inputs: list[Path], out: Path, par: Parallel, gold: GoldenOptions, *, json_out: bool,
    force: bool, **model: Any,
) -> None:  # fmt: skip
    """``aapd detect DIR_OR_GLOB... --out DET_DIR`` (`aapd_tools.workflows.batch`)."""
    from aapd_tools.cli.tables import metrics_lines, runs_table
    from aapd_tools.execute import make_executor
    from aapd_tools.workflows.batch import detect_many

    loaded = gold.prepare(force)
    ex = make_executor(par.workers, kind=par.executor, scheduler=par.scheduler, warm=("model",))
    try:
        res = detect_many(inputs, out, force=force, executor=ex, progress=bar("detect"), **model)
    finally:
        ex.close()
    failed = {r["run"]: r["error"] for r in res.failed}
    if json_out:
        gpart = finish_golden(res.golden, res.settings, gold, loaded, force=force,
                              json_out=True, failed=failed)  # fmt: skip
        print_json({"out": str(res.out), "runs": res.runs, "robots": res.robots,
                    "metrics": res.metrics, "failed": len(res.failed),
                    "warnings": res.warnings, **gpart})  # fmt: skip
    else:
        for w in res.warnings:
            print_warning(w)
        for r in res.failed:
            _skipped(r)
        out_console.print(runs_table(res.runs, res.robots))
        for line in metrics_lines(res.metrics or {}):
            out_console.print(line)
        gpart = finish_golden(res.golden, res.settings, gold, loaded, force=force,
                              json_out=False, failed=failed)  # fmt: skip
        err_console.print(
            f"wrote {res.out} ({len(res.runs) - len(res.failed)} of {len(res.runs)} runs, "
            f"{len(res.failed)} failed)"
        )
    if res.failed:
        raise typer.Exit(1)
    exit_on_drift(gpart)


def exit_on_drift(gpart: dict[str, Any]) -> None:
    """Exit 1 when the golden comparison found drift."""
    if not gpart.get("golden", {}).get("passed", True):
        raise typer.Exit(1)


def ingest_many_command(
    bags: list[Path], out: Path, par: Parallel, topic_map: Any, *, force: bool, json_out: bool
) -> None:
    """``aapd ingest DIR_OR_GLOB... --out DIR`` (`aapd_tools.workflows.batch_ingest`)."""
    from aapd_tools.execute import make_executor
    from aapd_tools.workflows.batch_ingest import ingest_many

    ex = make_executor(par.workers, kind=par.executor, scheduler=par.scheduler, warm=())
    try:
        res = ingest_many(bags, out, topic_map=topic_map, force=force, executor=ex,
                          progress=bar("ingest"))  # fmt: skip
    finally:
        ex.close()
    if json_out:
        print_json({"out": str(res.out), "runs": res.runs, "failed": len(res.failed)})
    else:
        for r in res.runs:
            for w in r.get("warnings", []):
                print_warning(f"{r['run']}: {w}")
            if r["status"] != "ok":
                _skipped(r)
        ok = [r for r in res.runs if r["status"] == "ok"]
        err_console.print(
            f"wrote {len(ok)} tables to {res.out} ({sum(r['rows'] for r in ok)} rows, "
            f"{len(res.failed)} of {len(res.runs)} bags failed)"
        )
    if res.failed:
        raise typer.Exit(1)
