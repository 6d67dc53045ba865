"""aapd-tools: find degrading robots in swarm logs with the AAPD model.

The data flows one way: ``sim`` -> bag -> ``ingest`` -> telemetry table -> ``model``
-> detections -> metrics -> report. docs/design.md describes the contracts between stages.
"""

import sys as _sys

__version__ = "0.1.0"

if "--multiprocessing-fork" in _sys.orig_argv:
    # a worker process spawned by multiprocessing (a Dask nanny's, for `aapd --executor
    # dask`) imports its parent's main module, the console script, first: from here on it
    # ignores SIGINT, the driver decides (docs/decisions.md, "Interrupts")
    import signal as _signal

    _signal.signal(_signal.SIGINT, _signal.SIG_IGN)

__all__ = ["__version__"]
