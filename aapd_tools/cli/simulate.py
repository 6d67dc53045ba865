"""``aapd simulate``: run a named scenario and write one file per replicate + a manifest.

The scenario names and output formats for ``--help`` come from `aapd_tools.vocab` (cheap);
the simulator is imported inside the command. Prints what it wrote on stdout.
"""

from __future__ import annotations

import json
from typing import Annotated

import typer

from aapd_tools.cli.common import handle_errors, out_console, print_json, progress
from aapd_tools.cli.manpage import AapdCommand
from aapd_tools.cli.options import Force, Json, OutDir
from aapd_tools.errors import SimError
from aapd_tools.vocab import OutputFormat, ScenarioName, choices

__all__ = ["parse_sets", "register", "simulate_command"]


def parse_sets(items: list[str] | None) -> dict[str, str]:
    """``["key=value", ...]`` -> {key: value}; a later key wins.

    Raises:
        SimError: an item without ``=`` or with an empty key.
    """
    out: dict[str, str] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            msg = f"--set {item!r}: expected key=value"
            raise SimError(msg)
        out[key.strip()] = value.strip()
    return out


@handle_errors
def simulate_command(
    scenario: Annotated[
        str,
        typer.Option(
            "--scenario", metavar="NAME", help=f"Scenario: {', '.join(choices(ScenarioName))}."
        ),
    ],
    out: OutDir,
    robots: Annotated[
        int | None,
        typer.Option("--robots", metavar="N", help="Swarm size N. [default: 10]"),
    ] = None,
    replicates: Annotated[int, typer.Option("--replicates", metavar="R", help="Replicates.")] = 1,
    seed: Annotated[int, typer.Option("--seed", metavar="S", help="Run seed.")] = 0,
    duration: Annotated[
        float | None,
        typer.Option("--duration", metavar="SEC", help="Simulated seconds. [default: 900]"),
    ] = None,
    fmt: Annotated[
        OutputFormat,
        typer.Option("--format", metavar="|".join(choices(OutputFormat)), help="Output format."),
    ] = OutputFormat.mcap,
    sets: Annotated[
        list[str] | None,
        typer.Option("--set", metavar="KEY=VALUE", help="A scenario parameter (repeatable)."),
    ] = None,
    force: Force = False,
    as_json: Json = False,
) -> None:
    """Simulate a swarm scenario; write DIR/<scenario>-r<k>.<ext> and DIR/manifest.json."""
    from aapd_tools import __version__
    from aapd_tools.atomic import atomic_dir, check_outputs
    from aapd_tools.sim.output import EXTENSIONS, get_writer
    from aapd_tools.sim.runner import iter_simulate, resolve

    overrides = parse_sets(sets)
    if replicates < 1:
        msg = f"--replicates must be ≥ 1, got {replicates}"
        raise SimError(msg)
    sc = resolve(scenario, robots=robots, duration_s=duration, overrides=overrides)
    writer = get_writer(fmt)
    check_outputs({"--out": out}, force=force, folders=["--out"])
    ext = EXTENSIONS[fmt]
    files = []
    with atomic_dir(out, force=force) as tmp:
        results = iter_simulate(sc, seed=seed, replicates=replicates)
        for result in progress(results, total=replicates, label=f"simulate {sc.name}"):
            k = result.meta["replicate"]
            name = f"{sc.name}-r{k}{ext}"
            writer(result, tmp / name)
            entropy = seed + sc.seed_offset
            seq = {"entropy": entropy, "spawn_key": [k]}
            files.append({"replicate": k, "seed": seed, "seed_sequence": seq, "file": name})
        manifest = {
            "aapd_version": __version__,
            "scenario": sc.name,
            "params": sc.to_dict(),
            "format": fmt.value,
            "seed": seed,
            "replicates": replicates,
            "files": files,
        }
        (tmp / "manifest.json").write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    if as_json:
        print_json({**manifest, "out": str(out), "warnings": []})
        return
    names = ", ".join(f["file"] for f in files[:3]) + (", ..." if len(files) > 3 else "")
    out_console.print(
        f"wrote {out}: {len(files)} replicate(s) of {sc.name} ({sc.robots} robots, "
        f"{sc.duration_s:g} s, {fmt.value}): {names}, manifest.json",
        markup=False, highlight=False,
    )  # fmt: skip


def register(app: typer.Typer) -> None:
    """Add ``aapd simulate`` to the application."""
    short = "Simulate a scenario of the paper into bags or Parquet."
    app.command("simulate", cls=AapdCommand, short_help=short)(simulate_command)
