"""The words ``--help`` shows come from `aapd_tools.vocab` (cheap); they must be the
library's own lists, and a help page must not load the library."""

from __future__ import annotations

import subprocess
import sys

from aapd_tools.vocab import ExperimentName, OutputFormat, ScenarioName, choices


def test_scenario_names_are_the_simulators():
    from aapd_tools.sim.output import EXTENSIONS
    from aapd_tools.sim.scenario import SCENARIOS

    assert list(SCENARIOS) == list(choices(ScenarioName))
    assert set(EXTENSIONS) == set(OutputFormat)


def test_experiment_names_are_reproduces():
    from aapd_tools.reproduce.experiments import ORDER

    assert ["all", *ORDER] == list(choices(ExperimentName))


def test_help_loads_no_library_module():
    code = (
        "import sys\n"
        "from aapd_tools.cli.main import main\n"
        "for argv in (['--help'], ['detect', '--help'], ['simulate', '--help']):\n"
        "    try:\n"
        "        main(argv)\n"
        "    except SystemExit:\n"
        "        pass\n"
        "heavy = ('numpy', 'pandas', 'matplotlib', 'numba', 'pyarrow', 'pydantic', 'rich',\n"
        "         'aapd_tools.sim', 'aapd_tools.model', 'aapd_tools.ingest')\n"
        "sys.stderr.write(' '.join(m for m in heavy if m in sys.modules))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stderr == "", r.stderr


def test_detect_loads_no_matplotlib():
    # `aapd detect` prints numbers through aapd_tools.report.format but never draws:
    # matplotlib (~0.4 s of CPU per run) loads on the first figure only
    code = (
        "import sys\n"
        "import aapd_tools.cli.batch, aapd_tools.cli.tables, aapd_tools.workflows.batch\n"
        "import aapd_tools.report\n"
        "sys.stderr.write(' '.join(m for m in sys.modules if m.startswith('matplotlib')))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stderr == "", r.stderr[:200]
