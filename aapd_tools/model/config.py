"""Model parameters: frozen, validated dataclasses with the paper's values as defaults.

Defaults are the paper's Table 1 (arXiv 2412.19942; docs/design.md §5). Every output
(detections, repertoires) stores `ModelConfig.to_dict` in its metadata, with
`ModelConfig.config_hash` and `ModelConfig.encoding_hash`; a repertoire is usable with a
config whose *encoding* (paratope length, normalisation, model version) is the same.

TOML layout (every key optional, unknown keys refused)::

    matching = "joint"            # or "per-dimension" (Eq. (1) as printed)
    suppression_scope = "all"     # or "range" (comm_range_m) or "nearest" (k_nearest)
    u = 1.2
    F = 1.0
    [motor]
    k1 = 0.24
    window = { s = 4.0, g = 5, k = 0 }
    [sensor]
    window = { s = 5.0, g = 5, k = 0 }
    [similarity]
    s = 1.5

Labelled variants beyond the paper (off by default; an option at its default is left
out of `ModelConfig.to_dict`, so the paper's config, its hashes and every output's
metadata stay exactly what they were)::

    y_residual = "signed"         # Y admission u test with Eq. (1)'s signed sum
    y_f = 1.0                     # learning threshold of Y_(n+1) (default: F)
    normal_repertoire = "yn.parquet"  # Y_N file (relative: to the TOML's folder)
    normal_f = 0.8                # learning threshold of Y_N (default: F)
    normal_max = 256              # size bound of Y_N per channel
    [motor]
    weights = [1.0, 1.0, 2.0]     # per-dimension weights of (v, ω, ΔP) in Eq. (1)
    kn = 0.3                      # gain of the normal-behaviour term in Eq. (2)
    sn = 1.5                      # s of m(p, ŷ_N) (default: the repertoire's s)
    stride = 30                   # a computation every 30 samples on the latest |W|
    smooth = 18                   # 3 s trailing moving average of the samples
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from aapd_tools.channels import ChannelSpec, spec_from_dict
from aapd_tools.errors import AapdWarning, ConfigError
from aapd_tools.tomlfile import load_toml
from aapd_tools.vocab import Channel, Matching, Reduce, Residual, Scope, choices, parse

__all__ = [
    "MATCHING_READINGS",
    "MODEL_VERSION",
    "SIMILARITY_REDUCE",
    "SUPPRESSION_SCOPES",
    "ChannelConfig",
    "MatchParams",
    "ModelConfig",
    "ModelWarning",
]

#: Version of the paratope encoding and update rules; repertoires from another are refused.
MODEL_VERSION = "1"

#: Readings of Eq. (1) (docs/design.md §5): "joint" applies G to the dimension-averaged
#: residual (the default, chosen on evidence: docs/decisions.md, "Matching reading"),
#: "per-dimension" is the equation as printed.
MATCHING_READINGS = choices(Matching)

#: How the u-similarity test (X and Y admission) reduces over offsets: "mean" as
#: Eq. (1), or "max" (best offset), a labelled variant, off by default
#: (docs/decisions.md, "u-test reduction").
SIMILARITY_REDUCE = choices(Reduce)

#: Whose W enters Eq. (2)'s suppression sum: "all" N − 1 others (the paper, global
#: communication; the default), "range" (within ``comm_range_m`` metres) or "nearest"
#: (the ``k_nearest`` closest), labelled variants for a swarm that talks locally
#: (docs/decisions.md, "Local suppression scope").
SUPPRESSION_SCOPES = choices(Scope)

#: Labelled variants' keys at their default (off): left out of `ModelConfig.to_dict`.
_VARIANT_OFF: dict[str, Any] = {
    "suppression_scope": Scope.all.value,
    "comm_range_m": 3.0,
    "k_nearest": 9,
    "y_residual": Residual.absolute.value,
    "y_f": None,
    "normal_repertoire": "",
    "normal_f": None,
    "normal_max": 256,
}

#: Per-channel variant keys at their default (off): left out of `ModelConfig.to_dict`.
_CHANNEL_OFF: dict[str, Any] = {"kn": 0.0, "sn": None, "stride": None, "smooth": 1}


class ModelWarning(AapdWarning):
    """A model choice made on the input's behalf (e.g. motor channel run without power)."""


def _fail(msg: str) -> None:
    raise ConfigError(msg)


def _check_pos(name: str, value: float, *, strict: bool = True) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        _fail(f"{name} must be a number, got {value!r}")
    if not math.isfinite(value) or (value <= 0 if strict else value < 0):
        _fail(f"{name} must be {'> 0' if strict else '>= 0'} and finite, got {value!r}")


def _check_int(name: str, value: int, minimum: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        _fail(f"{name} must be an integer >= {minimum}, got {value!r}")


@dataclass(frozen=True)
class MatchParams:
    """Parameters of one use of Eq. (1), the matching specificity.

    Attributes:
        s: matching threshold (residual units: sum of |Δ| over the overlap, on [0, 1] axes).
        g: offset step (samples).
        k: extra offsets allowed beyond the length difference (samples).
    """

    s: float = 1.5
    g: int = 1
    k: int = 10

    def __post_init__(self) -> None:
        _check_pos("s", self.s)
        _check_int("g", self.g, 1)
        _check_int("k", self.k, 0)


@dataclass(frozen=True)
class ChannelConfig:
    """Parameters of Eq. (2), the population dynamics, for one channel (X_M or X_S).

    Attributes:
        window: m(p_i, W) parameters (own and neighbours' behavioural windows).
        repertoire: m(p_i, ŷ_j) parameters (matching against Y).
        k1: stimulation gain of the best Y match.
        k2: suppression gain, scaled to k̂2 = k2·9/N_others (§Multiple Degrading Robots
            & Varying Swarm Size).
        k3: constant decay per computation.
        weights: per-dimension weights of Eq. (1)'s matching, in the channel's column
            order (motor: v, ω, ΔP); empty (default) = unweighted, the paper's. A labelled
            variant (§Degradation in a Single Robot: ΔP "may need greater weighting");
            scaled to mean 1 so s keeps its meaning (docs/decisions.md, "ΔP weighting").
        kn: gain of the normal-behaviour term of Eq. (2), k_N in
            m(p_i, W_self)·(1 + k1·max_j m(p_i, ŷ_j) − k_N·max_j m(p_i, ŷ^N_j)); 0
            (default) = off, the paper's. A labelled variant (§Future Work: "learned
            paratopes of normal behaviour to counterbalance"; `aapd_tools.model.normal`,
            docs/decisions.md, "Normal-behaviour repertoire").
        sn: s of m(p_i, ŷ^N_j) (g and k are the repertoire's); None (default) = the
            repertoire's s.
        stride: samples between computations; None (default) = |W|, the paper's
            non-overlapping W. A labelled variant: with a stride below |W| each
            computation reads the latest |W| samples (overlapping W) and its Eq. (2)
            step is scaled by stride/|W| (the first since the start or a repair, which
            sees |W| new samples, is a whole step), so populations move at the paper's
            rate per second while a detection can come every stride samples
            (docs/decisions.md, "Computation stride").
        smooth: samples of a trailing moving average applied to the channel's
            normalised samples before they enter paratopes and W (a robot's own
            samples since its start or repair; fewer at first); 1 (default) = off, the
            paper's. A labelled variant: an oscillation faster than Eq. (1)'s offset
            step (a one-wheel robot jittering against a wall) matches neither itself nor
            anyone, so Eq. (2) never stimulates it; averaged over a few seconds it is a
            steady, foreign behaviour (docs/decisions.md, "A dead wheel among ideal
            robots").
    """

    window: MatchParams = field(default_factory=lambda: MatchParams(4.0, 5, 0))
    repertoire: MatchParams = field(default_factory=lambda: MatchParams(1.5, 1, 10))
    k1: float = 0.24
    k2: float = 0.3
    k3: float = 1.2
    weights: tuple[float, ...] = ()
    kn: float = 0.0
    sn: float | None = None
    stride: int | None = None
    smooth: int = 1

    def __post_init__(self) -> None:
        _check_pos("k1", self.k1, strict=False)
        _check_int("smooth", self.smooth, 1)
        if self.stride is not None:
            _check_int("stride", self.stride, 1)
        _check_pos("kn", self.kn, strict=False)
        if self.sn is not None:
            _check_pos("sn", self.sn)
            object.__setattr__(self, "sn", float(self.sn))
        object.__setattr__(self, "kn", float(self.kn))
        _check_pos("k2", self.k2, strict=False)
        _check_pos("k3", self.k3, strict=False)
        if not isinstance(self.weights, list | tuple):
            _fail(f"weights must be a list of numbers, got {self.weights!r}")
        for w in self.weights:
            _check_pos("weights", w)
        object.__setattr__(self, "weights", tuple(float(w) for w in self.weights))
        if not isinstance(self.window, MatchParams) or not isinstance(self.repertoire, MatchParams):
            _fail("window and repertoire must be MatchParams")

    def dim_weights(
        self, columns: tuple[str, ...], all_columns: tuple[str, ...]
    ) -> np.ndarray | None:
        """Weights [len(columns)] scaled to mean 1, or None when unweighted.

        ``all_columns`` is the channel's full column order (the order of ``weights``);
        a channel running on fewer columns (motor without power) keeps their weights.
        """
        if not self.weights:
            return None
        if len(self.weights) != len(all_columns):
            _fail(f"weights has {len(self.weights)} values, the channel has "
                  f"{len(all_columns)} dimensions {all_columns}")  # fmt: skip
        w = np.array([self.weights[all_columns.index(c)] for c in columns], dtype=np.float64)
        if np.all(w == w[0]):
            return None  # equal weights scale to 1: the paper's matching
        return w / w.mean()


def _sensor_default() -> ChannelConfig:
    return ChannelConfig(MatchParams(5.0, 5, 0), MatchParams(3.3, 1, 10), 0.18, 0.3, 1.2)


@dataclass(frozen=True)
class ModelConfig:
    """Every parameter of the AAPD model (docs/design.md §5), Table 1's values as defaults.

    Attributes:
        motor: Eq. (2) parameters of X_M.
        sensor: Eq. (2) parameters of X_S.
        similarity: Eq. (1) parameters of the u test (X and Y admission).
        u: similarity threshold: a candidate with m > u against a member is dropped.
        F: detection threshold on a population x_i.
        l: paratope length (samples; 5 s at 6 Hz).
        window_len: |W| (samples; 50 s at 6 Hz); also the computation period (unless a
            channel's ``stride`` says otherwise).
        sample_rate_hz: f_s.
        matching: "joint" (default) or "per-dimension" reading of Eq. (1) (`Matching`).
        similarity_reduce: "mean" (Eq. (1)) or "max" over offsets, u test only (`Reduce`).
        y_residual: "absolute" (default) or "signed" residuals in the u test of the Y
            admission only (`Residual`; a labelled variant: docs/decisions.md,
            "Signed Y admission").
        y_f: the learning threshold of Y_(n+1): in training runs, populations above it
            are the candidates (the paper's rule: above F, its detection threshold; None,
            the default, = F). A labelled variant, so a profile that detects at a low F
            need not learn every population that crosses it (docs/decisions.md,
            "Y learning threshold").
        v_max: maximum linear speed (m/s), normalises v.
        axle_m: wheel separation a (m); ω_max = 2·v_max/a.
        dp_max: ΔP_max (fraction of P_max per s), normalises ΔP.
        r_max: maximum sensing range (m), normalises γ.
        clip: clip normalised values to [0, 1] (off: noise may leave the axis a little).
        k2_reference: the swarm size term of k̂2 = k2·k2_reference/N_others (9 in the paper).
        lpf: LPF moving-robots rule on X_M: compute only when the robot and at least
            ``min_moving_others`` others are moving; only moving robots' W suppress.
        min_moving_others: the "4 others" of the LPF rule.
        min_others: minimum number of other robots with a full W for any computation.
        suppression_scope: whose W the suppression sum runs over (`Scope`): "all" N − 1
            others (the paper), "range" or "nearest" (labelled variants; they need the
            telemetry's x, y). k̂2's N_others is then the size of that set.
        comm_range_m: "range": others within this distance (m; inf allowed) of the
            robot at the computation sample.
        k_nearest: "nearest": the k closest others at the computation sample.
        normal_repertoire: path of a normal-behaviour repertoire Y_N
            (`aapd_tools.model.normal`; "" = none, the paper's); read from a TOML, a
            relative path is taken from the TOML's folder. Its channels' ``kn`` damp.
        normal_f: the learning threshold of Y_N: populations above it on healthy robots
            of training runs are learnt (None = F).
        normal_max: Y_N's size bound per channel (the strongest populations first).
    """

    motor: ChannelConfig = field(default_factory=ChannelConfig)
    sensor: ChannelConfig = field(default_factory=_sensor_default)
    similarity: MatchParams = field(default_factory=MatchParams)
    u: float = 1.2
    F: float = 1.0
    l: int = 30
    window_len: int = 300
    sample_rate_hz: int = 6
    matching: str = Matching.joint.value
    similarity_reduce: str = Reduce.mean.value
    y_residual: str = Residual.absolute.value
    y_f: float | None = None
    v_max: float = 0.22
    axle_m: float = 0.16
    dp_max: float = 1.0 / 300.0
    r_max: float = 4.0
    clip: bool = False
    k2_reference: float = 9.0
    lpf: bool = False
    min_moving_others: int = 4
    min_others: int = 1
    suppression_scope: str = Scope.all.value
    comm_range_m: float = 3.0
    k_nearest: int = 9
    normal_repertoire: str = ""
    normal_f: float | None = None
    normal_max: int = 256
    channels: tuple[ChannelSpec, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.channels, list | tuple) or not all(
            isinstance(c, ChannelSpec) for c in self.channels
        ):
            _fail("channels must be channel specs (aapd_tools.channels)")
        object.__setattr__(self, "channels", tuple(self.channels))
        names = [c.name for c in self.channels]
        if len(set(names)) != len(names):
            _fail(f"channels: {names[0]!r} is defined twice")
        _check_pos("u", self.u)
        _check_pos("F", self.F, strict=False)
        _check_int("l", self.l, 1)
        _check_int("window_len", self.window_len, 1)
        _check_int("sample_rate_hz", self.sample_rate_hz, 1)
        if self.window_len < self.l or self.window_len % self.l:
            _fail(f"window_len ({self.window_len}) must be a multiple of l ({self.l})")
        # stored as the plain words, so to_dict / to_json / the hashes stay plain strings
        object.__setattr__(self, "matching", parse(Matching, self.matching, "matching").value)
        reduce = parse(Reduce, self.similarity_reduce, "similarity_reduce").value
        object.__setattr__(self, "similarity_reduce", reduce)
        resid = parse(Residual, self.y_residual, "y_residual").value
        object.__setattr__(self, "y_residual", resid)
        if self.y_f is not None:
            _check_pos("y_f", self.y_f, strict=False)
            object.__setattr__(self, "y_f", float(self.y_f))
        for name in ("v_max", "axle_m", "dp_max", "r_max", "k2_reference"):
            _check_pos(name, getattr(self, name))
        _check_int("min_moving_others", self.min_moving_others, 1)
        _check_int("min_others", self.min_others, 1)
        scope = parse(Scope, self.suppression_scope, "suppression_scope").value
        object.__setattr__(self, "suppression_scope", scope)
        rng = self.comm_range_m
        if isinstance(rng, bool) or not isinstance(rng, int | float) or not rng > 0:
            _fail(f"comm_range_m must be a number > 0 (m; inf allowed), got {rng!r}")
        object.__setattr__(self, "comm_range_m", float(rng))
        _check_int("k_nearest", self.k_nearest, 1)
        if not isinstance(self.normal_repertoire, str):
            _fail(f"normal_repertoire must be a path (string), got {self.normal_repertoire!r}")
        if self.normal_f is not None:
            _check_pos("normal_f", self.normal_f, strict=False)
            object.__setattr__(self, "normal_f", float(self.normal_f))
        _check_int("normal_max", self.normal_max, 1)
        for name in ("clip", "lpf"):
            if not isinstance(getattr(self, name), bool):
                _fail(f"{name} must be true or false")
        for name in choices(Channel):
            if not isinstance(getattr(self, name), ChannelConfig):
                _fail(f"{name} must be a ChannelConfig")
            stride = getattr(self, name).stride
            if stride is not None and stride > self.window_len:
                _fail(f"{name}.stride ({stride}) must be at most window_len ({self.window_len})")

    @property
    def joint(self) -> bool:
        """True for the joint reading of Eq. (1)."""
        return self.matching == Matching.joint

    def period(self, name: str) -> int:
        """Samples between computations of channel ``name``: its ``stride``, or |W|."""
        stride = self.channel(name).stride
        return self.window_len if stride is None else stride

    @property
    def omega_max(self) -> float:
        """ω_max = 2·v_max/a (rad/s)."""
        return 2.0 * self.v_max / self.axle_m

    def custom(self, name: str) -> ChannelSpec | None:
        """The channel file's channel ``name`` (`aapd_tools.channels`), None if none."""
        return next((c for c in self.channels if c.name == name), None)

    def channel(self, name: str) -> ChannelConfig:
        """The Eq. (2) parameters of channel ``name`` ("motor", "sensor", or a channel
        file's: the motor channel's Table 1 values with the file's ``tolerance`` as the
        window's s)."""
        spec = self.custom(name)
        if spec is not None and name not in choices(Channel):
            return dataclasses.replace(
                self.motor, window=dataclasses.replace(self.motor.window, s=spec.window_s)
            )
        if name not in choices(Channel):
            _fail(f"unknown channel {name!r} (motor or sensor)")
        return self.motor if name == Channel.motor else self.sensor

    def to_dict(self) -> dict[str, Any]:
        """Nested plain dict (the TOML layout); `from_dict` inverts it.

        Variant options at their default (off) are left out, so the paper's config
        gives the same dict, JSON and hashes as before the variants existed.
        """
        out = dataclasses.asdict(self)
        if self.channels:
            out["channels"] = [c.to_dict() for c in self.channels]
        else:
            del out["channels"]
        for key, off in _VARIANT_OFF.items():
            if out.get(key) == off:
                del out[key]
        for ch in choices(Channel):
            out[ch]["weights"] = list(out[ch]["weights"])
            if not out[ch]["weights"]:
                del out[ch]["weights"]
            for key, off in _CHANNEL_OFF.items():
                if out[ch].get(key) == off:
                    del out[ch][key]
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ModelConfig:
        """Build a config from a nested dict; unknown keys raise `ConfigError`."""
        if not isinstance(data, dict):
            _fail("config must be a table")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            _fail(f"unknown config key {unknown[0]!r}")
        kwargs: dict[str, Any] = {}
        for key, value in data.items():
            if key in choices(Channel):
                base = cls().channel(key)
                kwargs[key] = _channel_from(key, value, base)
            elif key == "similarity":
                kwargs[key] = _match_from(key, value, MatchParams())
            elif key == "channels":
                if not isinstance(value, list | tuple):
                    _fail("channels must be a list of channel tables")
                kwargs[key] = tuple(spec_from_dict(v) for v in value)
            else:
                kwargs[key] = value
        try:
            return cls(**kwargs)
        except TypeError as err:
            msg = f"bad config: {err}"
            raise ConfigError(msg) from err

    @classmethod
    def from_toml(cls, path: Path | str) -> ModelConfig:
        """Read a config TOML file (see module docstring); missing keys keep defaults.

        A relative ``normal_repertoire`` is taken from the TOML's folder (stored
        resolved); a missing file is refused here, before any work.
        """
        cfg = load_toml(path, "config", cls.from_dict)
        if not cfg.normal_repertoire:
            return cfg
        yn = Path(path).parent / Path(cfg.normal_repertoire).expanduser()
        if not yn.is_file():
            msg = f"{path}: normal_repertoire {cfg.normal_repertoire}: no such file"
            raise ConfigError(msg)
        return dataclasses.replace(cfg, normal_repertoire=str(yn.resolve()))

    def to_json(self) -> str:
        """Canonical JSON of `to_dict` (sorted keys)."""
        return json.dumps(self.to_dict(), sort_keys=True)

    def config_hash(self) -> str:
        """First 12 hex digits of SHA-256 over the canonical JSON and `MODEL_VERSION`.

        A ``normal_repertoire`` counts by its file's bytes, not its path (stored
        resolved, the path differs from install to install; the same Y_N, the same hash).
        """
        ident = self.to_dict()
        if self.normal_repertoire:
            ident["normal_repertoire"] = _file_digest(self.normal_repertoire)
        text = f"{MODEL_VERSION}:{json.dumps(ident, sort_keys=True)}"
        return hashlib.sha256(text.encode()).hexdigest()[:12]

    def encoding_hash(self) -> str:
        """Hash of what fixes a paratope's meaning (version, l, normalisation, clip)."""
        enc = {
            "version": MODEL_VERSION,
            "l": self.l,
            "v_max": self.v_max,
            "axle_m": self.axle_m,
            "dp_max": self.dp_max,
            "r_max": self.r_max,
            "clip": self.clip,
            "sample_rate_hz": self.sample_rate_hz,
        }
        smooth = {ch: self.channel(ch).smooth for ch in choices(Channel)}
        if any(w != 1 for w in smooth.values()):  # the smoothing variant (off: unchanged)
            enc["smooth"] = smooth
        return hashlib.sha256(json.dumps(enc, sort_keys=True).encode()).hexdigest()[:12]


def _file_digest(path: str) -> str:
    """``sha256:<hex>`` of a file's bytes, or the path itself when it cannot be read."""
    try:
        return "sha256:" + hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return path


def _match_from(where: str, value: Any, base: MatchParams) -> MatchParams:
    if not isinstance(value, dict):
        _fail(f"{where} must be a table with s, g, k")
    unknown = sorted(set(value) - {"s", "g", "k"})
    if unknown:
        _fail(f"unknown config key {where}.{unknown[0]}")
    try:
        return dataclasses.replace(base, **value)
    except ConfigError as err:
        msg = f"{where}: {err}"
        raise ConfigError(msg) from err


def _channel_from(where: str, value: Any, base: ChannelConfig) -> ChannelConfig:
    if not isinstance(value, dict):
        _fail(f"{where} must be a table")
    names = {f.name for f in dataclasses.fields(ChannelConfig)}
    unknown = sorted(set(value) - names)
    if unknown:
        _fail(f"unknown config key {where}.{unknown[0]}")
    kwargs = dict(value)
    for key in ("window", "repertoire"):
        if key in kwargs:
            kwargs[key] = _match_from(f"{where}.{key}", kwargs[key], getattr(base, key))
    try:
        return dataclasses.replace(base, **kwargs)
    except ConfigError as err:
        msg = f"{where}: {err}"
        raise ConfigError(msg) from err
