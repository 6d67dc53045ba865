"""The warnings one command gives its user: every stage's, each once, in order (`WarningLog`).

Every stage that notices something about the user's input says so in words (a cut-short
bag, robots left out, gaps, missing fields, power unavailable, a channel that could not
run, too little to judge). The library returns those lines (ingest's report, the model's
`AapdWarning`s, which `WarningLog.capture` turns into lines) and the command collects
them in one `WarningLog`, which echoes each new line to stderr (``warning: ...``), is the
``warnings`` list of every ``--json`` object, and is stored in the metadata of the files
the command writes (`META_KEY`, a JSON list), so that the next stage (``aapd report``:
report.md, metrics.json) passes them on (docs/decisions.md, "Warnings travel").
"""

from __future__ import annotations

import contextlib
import json
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping

from aapd_tools.errors import AapdWarning

__all__ = ["LEGACY_KEYS", "META_KEY", "WarningLog", "from_meta"]

#: Parquet metadata key holding a file's warnings (JSON list of strings).
META_KEY = "aapd.warnings"
#: Older key of the same (ingested telemetry written before `META_KEY`), still read.
LEGACY_KEYS = ("aapd.ingest_warnings",)


def _clean(text: object) -> str:
    return " ".join(str(text).split())


def from_meta(meta: Mapping[str, str]) -> list[str]:
    """The warnings stored in a file's metadata (`META_KEY`, or a legacy key); [] if none."""
    out: list[str] = []
    for key in (META_KEY, *LEGACY_KEYS):
        raw = meta.get(key)
        if not raw:
            continue
        try:
            doc = json.loads(raw)
        except (TypeError, ValueError):
            doc = [raw]
        if isinstance(doc, list):
            out.extend(_clean(t) for t in doc if _clean(t))
        elif _clean(doc):
            out.append(_clean(doc))
    return list(dict.fromkeys(out))


class WarningLog:
    """Warnings for the user, once each, in the order they arose.

    Args:
        echo: called with each new line as it is added (e.g. print ``warning: ...`` on
            stderr); None to only collect.
    """

    def __init__(self, echo: Callable[[str], None] | None = None) -> None:
        self._echo = echo
        self._lines: dict[str, None] = {}

    def add(self, text: object, *, prefix: str = "") -> None:
        """Add one line (whitespace collapsed; ``prefix`` + ": " put before it when given
        and the line does not already start with it); a repeat is dropped."""
        line = _clean(text)
        if not line:
            return
        if prefix and not line.startswith(prefix):
            line = f"{prefix}: {line}"
        if line in self._lines:
            return
        self._lines[line] = None
        if self._echo is not None:
            self._echo(line)

    def extend(self, texts: Iterable[object], *, prefix: str = "") -> None:
        """`add` each of ``texts``."""
        for t in texts:
            self.add(t, prefix=prefix)

    @contextlib.contextmanager
    def capture(self, *, prefix: str = "") -> Iterator[WarningLog]:
        """Turn the `AapdWarning`s raised in the block into lines of this log.

        Other warnings are shown as usual. When the block raises, its warnings are
        dropped: the error is what the user reads.
        """
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", AapdWarning)
            yield self
        for w in caught:
            if issubclass(w.category, AapdWarning):
                self.add(w.message, prefix=prefix)
            else:
                warnings.showwarning(w.message, w.category, w.filename, w.lineno)

    @property
    def lines(self) -> list[str]:
        """The lines so far, in order."""
        return list(self._lines)

    def __len__(self) -> int:
        return len(self._lines)

    def __iter__(self) -> Iterator[str]:
        return iter(list(self._lines))

    def meta(self) -> dict[str, str]:
        """``{META_KEY: JSON list}`` for a file's metadata (the list may be empty)."""
        return {META_KEY: json.dumps(self.lines)}
