"""The package's fixed words: channels, diagnosis labels, readings, engines, faults, policies.

Each is a `StrEnum`, so a member equals its string (``Channel.motor == "motor"``) and
tables, JSON and TOML keep plain strings. Validate a user's word with
`parse`, which names the choices in its error.
"""

from __future__ import annotations

from enum import StrEnum
from typing import TypeVar

from aapd_tools.errors import ConfigError

__all__ = [
    "Algorithm",
    "Channel",
    "ChannelChoice",
    "ChannelNames",
    "ChannelSelection",
    "CountFrom",
    "DetectorName",
    "Diagnosis",
    "Engine",
    "ExecutorKind",
    "Fault",
    "Label",
    "Maintenance",
    "Matching",
    "Objective",
    "Profile",
    "Reduce",
    "Residual",
    "Scope",
    "channel_choice",
    "choices",
    "parse",
]


class Channel(StrEnum):
    """The built-in model channels: the repertoire X_M (motors) or X_S (sensor).

    Channel names are plain strings at the boundaries (a channel file may name any
    channel); this enum names only the two the paper defines. A bag's topic connection
    is `aapd_tools.rosio.read.Connection`.
    """

    motor = "motor"
    sensor = "sensor"


class ChannelSelection(StrEnum):
    """Which channels a command runs (``--channel``)."""

    motor = "motor"
    sensor = "sensor"
    both = "both"

    @property
    def channels(self) -> tuple[Channel, ...]:
        """The channels selected, motor first."""
        if self is ChannelSelection.both:
            return (Channel.motor, Channel.sensor)
        return (Channel(self.value),)


class ChannelNames(tuple[str, ...]):
    """``--channel NAME[,NAME...]``: channels chosen by name (a channel file's too);
    reads like a `ChannelSelection` (``channels``, ``value``)."""

    @property
    def channels(self) -> tuple[str, ...]:
        """The names, in the order given."""
        return tuple(self)

    @property
    def value(self) -> str:
        """The names joined by commas."""
        return ",".join(self)


#: What ``--channel`` gives: motor|sensor|both, or names.
ChannelChoice = ChannelSelection | ChannelNames


def channel_choice(text: str) -> ChannelChoice:
    """``--channel``'s value: motor, sensor or both, else comma-separated names."""
    if text in {c.value for c in ChannelSelection}:
        return ChannelSelection(text)
    names = [n.strip() for n in text.split(",") if n.strip()]
    return ChannelNames(dict.fromkeys(names))


class Label(StrEnum):
    """Ground-truth label of a learned paratope ŷ (§Diagnosis)."""

    left = "left"
    right = "right"
    both = "both"
    sensor = "sensor"
    false_positive = "false-positive"
    unlabelled = "unlabelled"


#: The motor sub-classes of a diagnosis.
MOTOR_LABELS: tuple[Label, ...] = (Label.left, Label.right, Label.both)


class Diagnosis(StrEnum):
    """The diagnosis a detection carries."""

    left = "left"
    right = "right"
    both = "both"
    sensor = "sensor"
    false_positive = "false-positive"
    undiagnosed = "undiagnosed"


class DetectorName(StrEnum):
    """The detectors ``--detector`` names: AAPD and its peers (docs/design.md §5)."""

    aapd = "aapd"
    zscore = "zscore"
    iforest = "iforest"
    crm = "crm"
    gbm = "gbm"


class Matching(StrEnum):
    """Readings of Eq. (1): G on the dimension-averaged residual (joint) or per dimension."""

    joint = "joint"
    per_dimension = "per-dimension"


class Reduce(StrEnum):
    """How the u test reduces Eq. (1) over offsets: the mean (as printed) or the best one."""

    mean = "mean"
    max = "max"


class Scope(StrEnum):
    """Whose W enters a robot's suppression sum: all others (the paper), those within
    communication range, or the k nearest (labelled variants)."""

    all = "all"
    range = "range"
    nearest = "nearest"


class Residual(StrEnum):
    """How Eq. (1)'s residual sums the differences in the Y admission u test."""

    absolute = "absolute"  # Σ|p − q| (the default everywhere; docs/design.md §5)
    signed = "signed"  # Σ(p − q), as Eq. (1) is printed (labelled variant, Y admission only)


class Engine(StrEnum):
    """Compute engines: compiled numba kernels (default) or the numpy reference."""

    numba = "numba"
    numpy = "numpy"


class ExecutorKind(StrEnum):
    """Where parallel tasks run (``--executor``; `aapd_tools.execute.make_executor`)."""

    process = "process"  # a process pool on this machine (serial for one worker)
    dask = "dask"  # Dask distributed: a LocalCluster, or the cluster of --scheduler


class Profile(StrEnum):
    """Named parameter sets of ``aapd detect --profile`` (`aapd_tools.model.profiles`)."""

    paper = "paper"  # Table 1 (the defaults)
    tuned = "tuned"  # the committed `aapd tune` result (aapd_tools/data/tuned.toml)
    normal = "normal"  # Y_N + thresholds moved earlier (aapd_tools/data/normal.toml)


class Objective(StrEnum):
    """What ``aapd tune`` maximises (`aapd_tools.tune.search.objective_value`)."""

    delta = "delta"  # median δ_TP s.t. pooled Ψ_F ≤ 0.01 and median Ψ_T ≥ 0.8
    fbeta = "fbeta"  # pooled F_β s.t. Ψ_F ≤ 0.01
    latency = "latency"  # minus median latency s.t. Ψ_F ≤ 0.01


class Fault(StrEnum):
    """Complete failure types of §Spontaneous Faults and Environmental Variations."""

    none = "none"
    H1 = "H1"
    H2 = "H2"
    H3 = "H3"


class Maintenance(StrEnum):
    """Built-in maintenance policies of the simulator."""

    none = "none"
    oracle = "oracle"
    oracle_instant = "oracle-instant"


class CountFrom(StrEnum):
    """Where the metrics start counting a robot's time (``--count-from``)."""

    first_computation = "first-computation"  # from the robot's first computation
    zero = "0"  # from the start of the run


class Algorithm(StrEnum):
    """Foraging algorithms: global (GPF, Algorithm 1) or local positioning (LPF, Algorithm 2)."""

    GPF = "GPF"
    LPF = "LPF"


# -- command-line choices (cheap to import: ``--help`` needs them) --------------------------
__all__ += ["ExperimentName", "OutputFormat", "ScenarioName"]


class ScenarioName(StrEnum):
    """The simulator's named scenarios, one per experiment of the paper (``--scenario``).

    `aapd_tools.sim.scenario.SCENARIOS` has one factory per member (a test holds them equal).
    """

    d0_sweep = "d0-sweep"
    training = "training"
    single_degrading = "single-degrading"
    swarm_size = "swarm-size"
    multi_degrading = "multi-degrading"
    diagnosis = "diagnosis"
    complete_failure = "complete-failure"
    sudden = "sudden"
    foraging = "foraging"


class OutputFormat(StrEnum):
    """Formats ``aapd simulate --format`` writes."""

    parquet = "parquet"
    mcap = "mcap"
    rosbag2 = "rosbag2"
    rosbag1 = "rosbag1"


class ExperimentName(StrEnum):
    """``aapd reproduce``'s experiments in report order, and ``all``.

    `aapd_tools.reproduce.experiments.ORDER` lists the same names (a test holds them equal).
    """

    all = "all"
    repertoires = "repertoires"
    d0_sweep = "d0-sweep"
    single_degrading = "single-degrading"
    earliness = "earliness"
    swarm_size = "swarm-size"
    multi_degrading = "multi-degrading"
    diagnosis = "diagnosis"
    complete_failure = "complete-failure"
    sudden = "sudden"
    foraging = "foraging"
    comparison = "comparison"
    compare = "compare"
    calibration = "calibration"
    beyond = "beyond"


__all__ += ["MOTOR_LABELS"]

E = TypeVar("E", bound=StrEnum)


def choices(enum: type[StrEnum]) -> tuple[str, ...]:
    """The words of ``enum``, in definition order."""
    return tuple(m.value for m in enum)


def parse(enum: type[E], value: object, what: str) -> E:
    """``value`` as a member of ``enum``.

    Raises:
        ConfigError: ``value`` is not one of the words, named with the choices.
    """
    try:
        return enum(value)  # type: ignore[arg-type]
    except ValueError:
        msg = f"{what} must be one of {', '.join(choices(enum))}, got {value!r}"
        raise ConfigError(msg) from None


# -- simulator ----------------------------------------------------------------------------
__all__ += ["AvoidMode", "BatteryRule", "Coefficients", "NestRange", "RangeNoise"]


class Coefficients(StrEnum):
    """A group of a robot's coefficients: the motors (d_l, d_r), the sensor (d_S) or all.

    What a scenario degrades (``channel``) and what a recall repairs.
    """

    motor = "motor"
    sensor = "sensor"
    all = "all"


class RangeNoise(StrEnum):
    """How the 5 % noise on the sensing range r of Eq. (6) is drawn."""

    per_sample = "per-sample"
    per_robot = "per-robot"


class NestRange(StrEnum):
    """How far a robot sees a resource nest: r_max, or its own sensing range r."""

    r_max = "r_max"
    sensing = "sensing"


class BatteryRule(StrEnum):
    """When the battery is "low" (Algorithm 1): a fixed threshold or the range home."""

    fixed = "fixed"
    range = "range"


class AvoidMode(StrEnum):
    """The avoidance manoeuvre: the basic turn-and-commit, or with escalated turns."""

    basic = "basic"
    escape = "escape"
