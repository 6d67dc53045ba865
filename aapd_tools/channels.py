"""Channel files: AAPD channels from any topic and field (``--channels FILE.toml``).

A channel is a set of numbers per robot that the model watches like the paper's motor
channel: each field becomes a per-robot time series on the 6 Hz grid (telemetry column
``ch.<channel>.<field>``, docs/design.md §3), a paratope dimension, populations X,
detections. The minimal form needs two keys::

    [channels.wheel_effort]
    topic = "/{robot}/joint_states"     # {robot}: the robot id; any message type
    fields = ["effort[0]", "effort[1]", "effort[2]", "effort[3]"]

Optional keys (every one has a default that needs no tuning):

    when = "always"            # which samples count: "moving" (default: the robot's
                               #   moving flag; the others hold the last counted value;
                               #   a robot that never moves counts all) or "always"
    window = 120.0             # s: each field is read through the trailing mean of its
                               #   counted samples over this long (0: raw samples);
                               #   motion averages out, a lasting change stays
    scale = [[0.0, 6.0], ...]  # per field [lo, hi] mapped onto the model's [0, 1] axis
                               #   (one pair: every field); default: learnt from the
                               #   recording's own swarm (`aapd_tools.model.custom`)
    tolerance = 4.0            # s of m(p, W) (Eq. (1)), the residual a healthy robot's
                               #   paratope may have against the swarm (default 4.0)
    truth = "data"             # ground-truth field: health in [0, 1] (1 healthy, the
    truth_topic = "/{robot}/wheel_health"  #  d of docs/design.md §3); Ψ_T, Ψ_F with it
    label = "wheel bearings"   # words for outputs

A table named like a built-in channel (``[channels.motor]``) replaces it; other names
add channels beside them. Fields use the grammar of `aapd_tools.fieldexpr`. This module
only reads and checks the file (every layer may use it: ingest reads the topics, the
model the columns and options).
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from aapd_tools.errors import ConfigError
from aapd_tools.fieldexpr import parse
from aapd_tools.tomlfile import load_toml

__all__ = [
    "CHANNEL_PREFIX",
    "TRUTH_PREFIX",
    "WHEN",
    "ChannelSpec",
    "channels_from_dict",
    "column_channel",
    "load_channels",
]

#: Telemetry column prefix of a channel's fields: ``ch.<channel>.<field>``.
CHANNEL_PREFIX = "ch."
#: Telemetry column of a channel's ground truth: ``gt.<channel>``.
TRUTH_PREFIX = "gt."
#: Which samples of a channel count.
WHEN = ("always", "moving")
#: The default tolerance (the motor channel's window s, Table 1).
DEFAULT_TOLERANCE = 4.0

_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_KEYS = ("topic", "fields", "when", "window", "scale", "tolerance", "truth", "truth_topic",
         "label")  # fmt: skip
#: The default ``window`` (s): the trailing mean each field is read through.
DEFAULT_WINDOW_S = 120.0


def _fail(msg: str) -> None:
    raise ConfigError(msg)


@dataclass(frozen=True)
class ChannelSpec:
    """One channel of a channel file (module docstring).

    Attributes:
        name: the channel's name (``--channel``, outputs).
        topic: the topic, ``{robot}`` standing for the robot id.
        fields: field expressions, one paratope dimension each.
        when: "moving" (default) or "always".
        scale: per field (lo, hi) on the [0, 1] axis; empty: learnt from the swarm.
        tolerance: s of m(p, W); None: `DEFAULT_TOLERANCE`.
        truth: ground-truth field expression (health in [0, 1]); None: none.
        truth_topic: its topic (None: ``topic``).
        label: words for outputs.
    """

    name: str
    topic: str
    fields: tuple[str, ...]
    when: str = "moving"
    window: float = DEFAULT_WINDOW_S
    scale: tuple[tuple[float, float], ...] = ()
    tolerance: float | None = None
    truth: str | None = None
    truth_topic: str | None = None
    label: str = ""

    def __post_init__(self) -> None:
        where = f"channels.{self.name}"
        if not isinstance(self.name, str) or not _NAME.match(self.name):
            _fail(f"{where}: a channel name is a letter then letters, digits or _")
        if not isinstance(self.topic, str) or not self.topic.startswith("/"):
            _fail(f"{where}.topic: must be a topic name starting with / (got {self.topic!r})")
        if self.topic.count("{robot}") > 1 or "{" in self.topic.replace("{robot}", ""):
            _fail(f"{where}.topic: only {{robot}} may stand in a topic (got {self.topic!r})")
        if isinstance(self.fields, str) or not isinstance(self.fields, Sequence) or not self.fields:
            _fail(f"{where}.fields: must be a non-empty list of field expressions")
        fields = tuple(self.fields)
        for f in fields:
            parse(f, f"{where}.fields")
        if len({_key(f) for f in fields}) != len(fields):
            _fail(f"{where}.fields: a field is listed twice")
        object.__setattr__(self, "fields", tuple(_key(f) for f in fields))
        if self.when not in WHEN:
            _fail(f"{where}.when: must be one of {', '.join(WHEN)} (got {self.when!r})")
        object.__setattr__(self, "scale", _scale(self.scale, len(fields), where))
        win = self.window
        if isinstance(win, bool) or not isinstance(win, int | float) or not 0 <= win <= 3600:
            _fail(f"{where}.window: must be seconds in [0, 3600] (got {win!r})")
        object.__setattr__(self, "window", float(win))
        if self.tolerance is not None:
            tol = self.tolerance
            if isinstance(tol, bool) or not isinstance(tol, int | float) or not 0 < tol < 1e6:
                _fail(f"{where}.tolerance: must be a number > 0 (got {tol!r})")
            object.__setattr__(self, "tolerance", float(tol))
        if self.truth is not None:
            parse(self.truth, f"{where}.truth")
        if self.truth_topic is not None and (
            not isinstance(self.truth_topic, str) or not self.truth_topic.startswith("/")
        ):
            _fail(f"{where}.truth_topic: must be a topic name starting with /")
        if not isinstance(self.label, str):
            _fail(f"{where}.label: must be a string")

    @property
    def columns(self) -> tuple[str, ...]:
        """The telemetry columns of the fields, in order."""
        return tuple(f"{CHANNEL_PREFIX}{self.name}.{f}" for f in self.fields)

    @property
    def truth_column(self) -> str:
        """The telemetry column of the ground truth (present only with ``truth``)."""
        return f"{TRUTH_PREFIX}{self.name}"

    @property
    def window_s(self) -> float:
        """s of m(p, W)."""
        return DEFAULT_TOLERANCE if self.tolerance is None else self.tolerance

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (the config's JSON): keys at their default left out."""
        out: dict[str, Any] = {"name": self.name, "topic": self.topic, "fields": list(self.fields)}
        if self.when != "moving":
            out["when"] = self.when
        if self.window != DEFAULT_WINDOW_S:
            out["window"] = self.window
        if self.scale:
            out["scale"] = [list(p) for p in self.scale]
        for key in ("tolerance", "truth", "truth_topic"):
            if getattr(self, key) is not None:
                out[key] = getattr(self, key)
        if self.label:
            out["label"] = self.label
        return out


def _key(text: str) -> str:
    return "".join(text.split())


def _scale(value: Any, n: int, where: str) -> tuple[tuple[float, float], ...]:
    if value in ((), [], None):
        return ()
    pairs = value
    if isinstance(value, Sequence) and len(value) == 2 and all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in value
    ):
        pairs = [value] * n
    ok = isinstance(pairs, Sequence) and len(pairs) == n
    out = []
    for p in pairs if ok else ():
        if not (isinstance(p, Sequence) and len(p) == 2):
            ok = False
            break
        lo, hi = p
        if any(isinstance(v, bool) or not isinstance(v, int | float) for v in p) or not hi > lo:
            ok = False
            break
        out.append((float(lo), float(hi)))
    if not ok:
        _fail(f"{where}.scale: must be [lo, hi] (lo < hi) or one such pair per field ({n})")
    return tuple(out)


def channels_from_dict(doc: Mapping[str, Any]) -> tuple[ChannelSpec, ...]:
    """The channels of a parsed channel file; errors name the bad key."""
    for key in doc:
        if key != "channels":
            _fail(f"channel file: {key}: unknown section (channels)")
    tables = doc.get("channels", {})
    if not isinstance(tables, dict) or not tables:
        _fail("channel file: needs at least one [channels.NAME] table")
    out = []
    for name, body in tables.items():
        if not isinstance(body, dict):
            _fail(f"channels.{name}: must be a table")
        unknown = sorted(set(body) - set(_KEYS))
        if unknown:
            _fail(f"channels.{name}.{unknown[0]}: unknown key (one of {', '.join(_KEYS)})")
        for key in ("topic", "fields"):
            if key not in body:
                _fail(f"channels.{name}: {key} is missing")
        out.append(ChannelSpec(name=str(name), **body))
    return tuple(out)


def spec_from_dict(data: Mapping[str, Any]) -> ChannelSpec:
    """A `ChannelSpec` from its `ChannelSpec.to_dict` form (a config's ``channels``)."""
    if not isinstance(data, Mapping) or "name" not in data:
        _fail("config: channels: each entry must be a table with a name")
    unknown = sorted(set(data) - {"name", *_KEYS})
    if unknown:
        _fail(f"config: channels.{data['name']}.{unknown[0]}: unknown key")
    return ChannelSpec(**dict(data))


def load_channels(path: Path | str) -> tuple[ChannelSpec, ...]:
    """Read a channel file.

    Raises:
        ConfigError: unreadable file, bad TOML, or a bad key (named in the message).
    """
    return load_toml(path, "channel file", channels_from_dict)


def column_channel(column: str) -> tuple[str, str] | None:
    """(channel, field) of a ``ch.<channel>.<field>`` column, else None."""
    if not column.startswith(CHANNEL_PREFIX):
        return None
    name, _, fld = column[len(CHANNEL_PREFIX) :].partition(".")
    return (name, fld) if _NAME.match(name) and fld else None


def topic_robot(pattern: str, topic: str) -> str | None:
    """The robot id a topic gives for a channel's ``{robot}`` pattern (None: no match;
    "" for a pattern without ``{robot}`` that is the topic itself, or for the topic the
    pattern names without its ``/{robot}`` part: ``/joint_states`` of a one-robot bag
    for ``/{robot}/joint_states``; the caller names the robot by the namespace rule)."""
    if "{robot}" not in pattern:
        return "" if topic == pattern else None
    if topic == pattern.replace("/{robot}", "", 1):  # a one-robot bag's bare topic
        return ""
    head, _, tail = pattern.partition("{robot}")
    if not (topic.startswith(head) and topic.endswith(tail)) or len(topic) <= len(head) + len(tail):
        return None
    rid = topic[len(head) : len(topic) - len(tail)]
    return rid if "/" not in rid else None


def table_columns(specs: Sequence[ChannelSpec]) -> tuple[str, ...]:
    """The telemetry columns the channels add, in file order (fields, then truth)."""
    out: list[str] = []
    for s in specs:
        out.extend(s.columns)
        if s.truth is not None:
            out.append(s.truth_column)
    return tuple(out)


__all__ += ["spec_from_dict", "table_columns", "topic_robot"]
