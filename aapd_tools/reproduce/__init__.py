"""Reproduce every experiment of the paper on the simulator and model (`aapd reproduce`).

`reproduce` runs named experiments (`EXPERIMENTS`) through an `Executor` (a process
pool by default), caches each replicate's result under ``OUT/cache``, and writes
``OUT/REPRODUCTION.md``; `AapdPolicy` is the closed loop (the AAPD monitor as the
simulator's maintenance policy).
"""

from aapd_tools.execute.cache import Cache
from aapd_tools.execute.executor import (
    Executor,
    ProcessExecutor,
    SerialExecutor,
    make_executor,
    run_tasks,
)
from aapd_tools.reproduce.closed_loop import AapdPolicy, AapdPolicyFactory, RecallRecord
from aapd_tools.reproduce.context import Context, Offline, Section
from aapd_tools.reproduce.experiments import EXPERIMENTS
from aapd_tools.reproduce.run import ReproduceResult, reproduce, resolve_targets
from aapd_tools.reproduce.tasks import ClosedLoop, Task, run_task

__all__ = [
    "EXPERIMENTS",
    "AapdPolicy",
    "AapdPolicyFactory",
    "Cache",
    "ClosedLoop",
    "Context",
    "Executor",
    "Offline",
    "ProcessExecutor",
    "RecallRecord",
    "ReproduceResult",
    "Section",
    "SerialExecutor",
    "Task",
    "make_executor",
    "reproduce",
    "resolve_targets",
    "run_task",
    "run_tasks",
]
