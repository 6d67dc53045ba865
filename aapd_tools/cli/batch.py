"""The two forms of ``aapd detect`` and ``aapd ingest``, and golden files (not a command).

``--out FILE.parquet`` (or an existing file) is the one-file form: the inputs run here,
in turn, into one file. Any other ``--out`` is a folder: one run per recording, on the
executor (`aapd_tools.workflows.batch`, `aapd_tools.workflows.batch_ingest`). Both
forms keep the front door's rules (docs/decisions.md, "Outputs checked first",
"Warnings travel", "Streams and output folders"): every output is checked before any
work; the warnings are collected in one `aapd_tools.warnlog.WarningLog`, printed as
``warning: ...`` lines on stderr once the command has run, and are the ``warnings``
list of the ``--json`` object; results (tables, what was written, the golden verdict)
go to stdout.

Exit status: 0 all well; 1 the work ran but something is wrong with its result (an
input failed and was skipped, or ``--golden`` found drift); 2 nothing ran (a usage
error, an output refused, a bad config, repertoire, topic map or golden file).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, NamedTuple

import typer

from aapd_tools.cli.common import (
    bar,
    fail,
    new_log,
    out_console,
    print_json,
    print_warnings,
    settle,
)

__all__ = [
    "GoldenOptions",
    "Parallel",
    "detect_file_command",
    "detect_many_command",
    "exit_on_drift",
    "finish_golden",
    "ingest_many_command",
    "profile_config_path",
    "wants_dataset",
]


def _say(text: str) -> None:
    out_console.print(text, markup=False, highlight=False)


def _skipped(run: dict[str, Any]) -> str:
    """``skipped INPUT: why`` (the input named once)."""
    why = str(run["error"])
    return f"skipped {why}" if why.startswith(run["input"]) else f"skipped {run['input']}: {why}"


def profile_config_path(config: Path | None, profile: str) -> Path | None:
    """``--config`` or else ``--profile``'s TOML (None: the paper's); both given refused."""
    if config is not None and profile != "paper":
        raise fail("give --config or --profile, not both")
    if config is not None:
        return config
    from aapd_tools.model.profiles import profile_path

    return profile_path(profile)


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

    def make(self, warm: tuple[str, ...]) -> Any:
        """The executor they ask for (`aapd_tools.execute.make_executor`)."""
        from aapd_tools.execute import make_executor

        return make_executor(self.workers, kind=self.executor, scheduler=self.scheduler,
                             warm=warm)  # fmt: skip


class GoldenOptions(NamedTuple):
    """``--golden``, ``--write-golden``, ``--golden-tolerance``."""

    golden: Path | None
    write: Path | None
    tolerance: float

    def load(self) -> Any:
        """The golden file read (or None); a bad one is refused before any work."""
        from aapd_tools.workflows.golden import load_golden

        return load_golden(self.golden) if self.golden is not None else None


def finish_golden(
    runs: dict[str, Any], settings: dict[str, Any], opts: GoldenOptions, loaded: Any, log: Any,
    *, force: bool, json_out: bool, failed: dict[str, str] | None = None,
) -> dict[str, Any]:  # fmt: skip
    """Compare with and/or write the golden file; print what moved (stdout); the JSON
    part. Settings that differ from the golden file's are warnings, not drift."""
    from aapd_tools.cli.tables import drift_table
    from aapd_tools.workflows import golden as g

    part: dict[str, Any] = {}
    if loaded is not None:
        drift = g.compare_runs(runs, loaded.runs, tolerance=opts.tolerance, failed=failed)
        notes = g.setting_notes(settings, loaded.settings)
        log.extend(notes)
        part = {"file": str(opts.golden), "passed": not drift, "tolerance": opts.tolerance,
                "drift": g.drift_rows(drift), "notes": notes}  # fmt: skip
        if not json_out:
            if drift:
                out_console.print(drift_table(drift))
            moved = len({d.run for d in drift})
            verdict = f"{len(drift)} differences in {moved} runs" if drift else "no drift"
            _say(f"golden {opts.golden}: {verdict} ({len(loaded.runs)} runs)")
    if opts.write is not None:
        g.write_golden(opts.write, runs, settings, force=force)
        part["written"] = str(opts.write)
        if not json_out:
            _say(f"wrote golden {opts.write} ({len(runs)} runs)")
    return {"golden": part} if (opts.golden or opts.write) else {}


def exit_on_drift(gpart: dict[str, Any]) -> None:
    """Exit 1 when the golden comparison found drift."""
    if not gpart.get("golden", {}).get("passed", True):
        raise typer.Exit(1)


def _given(opts: dict[str, Any], gold: GoldenOptions) -> list[Path | None]:
    """What the command reads besides its recordings (an output may be none of them)."""
    return [opts["repertoire"], opts["config"], opts["topic_map"], opts["model"],
            *opts["train"], gold.golden]  # fmt: skip


def detect_file_command(
    inputs: list[Path], out: Path, gold: GoldenOptions, *, annotate: Path | None,
    json_out: bool, force: bool, **opts: Any,
) -> None:  # fmt: skip
    """``aapd detect INPUT... --out FILE.parquet`` (`aapd_tools.workflows.detect`);
    ``opts``: the model's and the detector's options (`detect_files`' keywords)."""
    from aapd_tools.atomic import check_outputs
    from aapd_tools.cli.tables import print_detect
    from aapd_tools.model.timeline import read_timeline
    from aapd_tools.workflows.detect import detect_files
    from aapd_tools.workflows.golden import records, settings_of

    settle()
    check_outputs({"--out": out, "--annotate": annotate, "--write-golden": gold.write},
                  inputs=[*inputs, *_given(opts, gold)], force=force)  # fmt: skip
    loaded = gold.load()
    log = new_log()
    res = detect_files(inputs, out, annotate=annotate, force=force, log=log,
                       progress=bar("detect"), **opts)  # fmt: skip
    if not json_out:
        print_detect(res)
    gpart: dict[str, Any] = {}
    if gold.golden is not None or gold.write is not None:
        tl = res.timeline if res.timeline is not None else read_timeline(out)[0]  # streamed
        gpart = finish_golden(records(tl), settings_of(res.meta), gold, loaded, log,
                              force=force, json_out=json_out)  # fmt: skip
    print_warnings(log)
    if json_out:
        print_json({"out": str(out), "detector": res.detector, "order": res.order,
                    "matching": res.matching,
                    "robots": res.robots, "metrics": res.metrics, "rows": res.rows,
                    "judged": res.judged,
                    "annotate": res.annotated.to_dict() if res.annotated else None,
                    "warnings": log.lines, **gpart})  # fmt: skip
    exit_on_drift(gpart)


def detect_many_command(
    inputs: list[Path], out: Path, par: Parallel, gold: GoldenOptions, *, json_out: bool,
    force: bool, **opts: Any,
) -> None:  # fmt: skip
    """``aapd detect DIR_OR_GLOB... --out DET_DIR`` (`aapd_tools.workflows.batch`); the
    detector is fitted once, here, and every run detected with it on the workers."""
    from aapd_tools.cli.tables import print_runs
    from aapd_tools.workflows.batch import check_batch_outputs, detect_many
    from aapd_tools.workflows.recordings import expand_recordings

    recs = expand_recordings(inputs)
    given = [*(r.path for r in recs), *_given(opts, gold)]
    check_batch_outputs(out, {"--write-golden": gold.write}, inputs=given, force=force)
    loaded = gold.load()
    log = new_log()
    ex = par.make(("model",))
    try:
        res = detect_many(inputs, out, force=force, executor=ex, progress=bar("detect"), **opts)
    finally:
        ex.close()
    log.extend(res.warnings)
    log.extend(_skipped(r) for r in res.failed)
    failed = {r["run"]: r["error"] for r in res.failed}
    if not json_out:
        print_runs(res)
    gpart = finish_golden(res.golden, res.settings, gold, loaded, log, force=force,
                          json_out=json_out, failed=failed)  # fmt: skip
    print_warnings(log)
    if json_out:
        print_json({"out": str(res.out), "detector": res.settings.get("detector"),
                    "runs": res.runs, "robots": res.robots,
                    "metrics": res.metrics, "failed": len(res.failed),
                    "judged": all(r.get("judged", False) for r in res.runs),
                    "warnings": log.lines, **gpart})  # fmt: skip
    if res.failed:
        raise typer.Exit(1)
    exit_on_drift(gpart)


def ingest_many_command(
    bags: list[Path], out: Path, par: Parallel, topic_map: Path | None, *, force: bool,
    json_out: bool,
) -> None:  # fmt: skip
    """``aapd ingest DIR_OR_GLOB... --out DIR`` (`aapd_tools.workflows.batch_ingest`)."""
    from aapd_tools.workflows.batch_ingest import ingest_many

    log = new_log()
    ex = par.make(())
    try:
        res = ingest_many(bags, out, topic_map=topic_map, force=force, executor=ex,
                          progress=bar("ingest"))  # fmt: skip
    finally:
        ex.close()
    for r in res.runs:
        log.extend(r.get("warnings", []), prefix=r["run"])
        if r["status"] != "ok":
            log.add(_skipped(r))
    print_warnings(log)
    ok = [r for r in res.runs if r["status"] == "ok"]
    if json_out:
        print_json({"out": str(res.out), "runs": res.runs, "failed": len(res.failed),
                    "warnings": log.lines})  # fmt: skip
    else:
        _say(f"wrote {len(ok)} tables to {res.out} ({sum(r['rows'] for r in ok)} rows, "
             f"{len(res.failed)} of {len(res.runs)} bags failed, {len(log)} warnings)")  # fmt: skip
    if res.failed:
        raise typer.Exit(1)
