"""Error classes: one root (`AapdError`) and one subclass per layer.

The CLI catches only `AapdError` and prints ``error: <message>`` (exit 2); anything
else is a bug and keeps its traceback. A lower layer's error is wrapped where layers
meet (``raise IngestError(f'{path}: {err}') from err``).
"""

from __future__ import annotations

__all__ = [
    "AapdError",
    "AapdWarning",
    "ConfigError",
    "EmptyResultError",
    "ExecutorError",
    "IngestError",
    "ModelError",
    "OutputError",
    "ReportError",
    "SimError",
    "TelemetryError",
]


class AapdError(Exception):
    """Root of every error this package raises on purpose (user input, files, config)."""


class AapdWarning(UserWarning):
    """Root of the warnings meant for the user (`aapd_tools.warnlog.WarningLog` collects them)."""


class ConfigError(AapdError):
    """A configuration value or file is invalid (unknown key, out-of-range value)."""


class TelemetryError(AapdError):
    """A telemetry or events table breaks the contract of `aapd_tools.telemetry`."""


class OutputError(AapdError):
    """An output cannot be written (exists without ``--force``, unwritable folder, an OS
    error while writing it: a full disk, a folder where no file can be made)."""


class SimError(AapdError):
    """The simulator was asked for something it cannot do (unknown scenario, N < 1)."""


class IngestError(AapdError):
    """A bag cannot be read or mapped to the telemetry table."""


class ModelError(AapdError):
    """The AAPD model cannot run on the given input (missing channel, bad repertoire)."""


class ReportError(AapdError):
    """Metrics or a report cannot be computed from the given detections."""


class EmptyResultError(AapdError):
    """The work ran, but its result is unusable (a repertoire of no paratopes): nothing
    is written and the command exits 1, not 2 (`exit_code`)."""

    exit_code = 1


class ExecutorError(AapdError):
    """Parallel work cannot run: no cluster at the address, or a task kept killing workers."""
