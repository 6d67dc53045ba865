"""Closed loop: the AAPD `Monitor` run live inside the simulator as a maintenance policy.

`AapdPolicy` implements the simulator's ``decide(t_ns, sample) -> recalls`` protocol
(`aapd_tools.sim.policy.MaintenancePolicy`); the simulator never imports the model, this
adapter lives on the reproduction side and imports both. Per sample it feeds every
robot's v, ω, ΔP, γ (and ``moving``) to one `Monitor`; a robot detected on a channel at
a computation is recalled on that channel (``motor``, ``sensor``, or ``all`` when both
fire at once); when the repair happens its X and W on that channel are cleared
(`Monitor.repair`) and it is monitored afresh.

Choices the paper does not make (written down here):

- instant recalls (Figs. 7-8, "reset and reinitialised with its original d") clear the
  monitor in the same sample; recalls to base clear it at the sample the simulator
  reports the repair (the robot's ``recalled`` flag falls while it is not lost);
- while a recall is pending the robot is still fed to the monitor (it is a member of the
  swarm that the others see), but its detections do not recall it again on a channel
  already pending; a detection on the other channel joins the pending recall (the
  simulator then repairs both on arrival, "according to the type of fault detected",
  §Foraging Performance, arXiv 2412.19942). ``merge_pending=False`` restores the
  earlier rule (every detection while pending dropped), which sent a robot detected on
  the second channel on its way home back out unrepaired on that channel and recalled it
  again once its detection held at the next computation;
- lost robots are absent from the monitor from the sample they are lost (their counters
  stop, their W leaves the others' suppression);
- a robot is recalled at most once per computation; the channel recalled is the channel
  whose computation detected it.
- recall slots (``recall_slots``, a labelled option, off by default): at most C robots
  on their way home at once, the other detections queued and served lowest ``d_est``
  first (``recall_order="severity"``) or first detected first (``"detection"``);
  `aapd_tools.reproduce.recall_queue`. Without it every detection is recalled at once.
- LPF (``config.lpf``): the paper says only when X_M computes ("if it and at least 4
  other robots are moving simultaneously", §Foraging Performance), not what enters W_M.
  ``lpf_window="all"`` (default) feeds every sample, so a robot's W_M and its l-blocks
  (candidate paratopes) include the samples it stood still (waiting for a chain);
  ``lpf_window="moving"`` (labelled option, off by default) feeds the motor monitor
  only the samples where the robot moves (a stationary sample is treated as absent on
  X_M: no block, no W sample, counters paused); X_S always gets every sample.

Speed: detections change only at computations, so samples are buffered and fed to the
monitor as one block ending at the next sample where any robot's computation can be due
(the monitor's own schedule, read from its counters); a repair flushes the buffer first.
Block feeding gives the same result as feeding sample by sample (`Monitor.feed`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from aapd_tools.errors import ConfigError
from aapd_tools.model.config import ModelConfig
from aapd_tools.model.monitor import Computation, Monitor
from aapd_tools.model.repertoire import Repertoire
from aapd_tools.reproduce.recall_queue import RecallQueue, SeverityWindow
from aapd_tools.sim.policy import Recall, Sample, below_d0
from aapd_tools.sim.scenario import Scenario
from aapd_tools.vocab import Channel, Scope

__all__ = ["AapdPolicy", "AapdPolicyFactory", "RecallRecord"]

#: What enters W_M in LPF mode (module docstring): every sample, or moving samples only.
LPF_WINDOWS = ("all", "moving")

#: The `Sample` fields fed to the monitor.
_FED = ("v", "omega", "power", "gamma", "moving")


@dataclass(frozen=True)
class RecallRecord:
    """One recall the monitor made: sample time, robot index, channel, diagnosis, the
    coefficients then, and the `d_est` it was queued with (NaN without recall slots)."""

    t_ns: int
    robot: int
    channel: str
    diagnosis: str | None
    d_l: float
    d_r: float
    d_s: float
    d_est: float = math.nan


class AapdPolicy:
    """The AAPD monitor as a maintenance policy (module docstring).

    Args:
        robots: swarm size N (robots tb3_0 … tb3_{N−1}).
        config: model parameters.
        repertoires: per channel the learned Y it uses (None: order 0 on that channel).
            A channel's Y must hold that channel (a single Repertoire may serve both).
        channels: channels monitored.
        instant: reset in place (True) or return to base (False).
        merge_pending: a detection on a channel not yet pending joins a pending recall
            (module docstring); False drops every detection while a recall is pending.
        lpf_window: in LPF mode, "all" samples (default) or only "moving" samples enter
            the motor monitor (module docstring).
        oracle: channels recalled by ground truth instead of a monitor, with their d0
            (e.g. ``{"sensor": 0.7}``: a robot is recalled on the sensor when d_S < 0.7,
            as `OracleMaintenance` does). For the foraging experiment's split of AAPD's
            cost between the channels; a channel may not be both monitored and oracle.
        recall_slots: at most this many robots with a pending recall at once, the rest
            queued (module docstring; None, the default: every detection at once, the
            paper's policy). Not with ``oracle``.
        recall_order: how the queue is served: "severity" (lowest d_est first) or
            "detection" (first detected first).
    """

    def __init__(
        self,
        robots: int,
        *,
        config: ModelConfig | None = None,
        repertoires: dict[str, Repertoire | None] | None = None,
        channels: Sequence[str] = (Channel.motor, Channel.sensor),
        instant: bool = False,
        merge_pending: bool = True,
        lpf_window: str = "all",
        oracle: Mapping[str, float] | None = None,
        recall_slots: int | None = None,
        recall_order: str = "severity",
    ) -> None:
        self.oracle = dict(oracle or {})
        if recall_slots is not None and self.oracle:
            msg = "recall_slots cannot be combined with oracle channels"
            raise ConfigError(msg)
        for ch, d0 in self.oracle.items():
            if ch not in tuple(Channel) or ch in channels or not 0.0 <= d0 <= 1.0:
                msg = (
                    f"oracle channel {ch}={d0}: needs motor or sensor, not monitored, "
                    "with d0 in [0, 1]"
                )
                raise ConfigError(msg)
        if lpf_window not in LPF_WINDOWS:
            msg = f"lpf_window must be one of {LPF_WINDOWS}, got {lpf_window!r}"
            raise ConfigError(msg)
        self.names = [f"tb3_{i}" for i in range(robots)]
        self.config = config or ModelConfig()
        reps = repertoires or {}
        self.channels = tuple(channels)
        # one monitor per channel, so each channel can use its own order's Y
        self.monitors = {
            ch: Monitor(
                self.names,
                config=self.config,
                repertoire=_only(reps.get(ch), ch),
                channels=(ch,),
            )
            for ch in self.channels
        }
        self.instant = instant
        self.merge_pending = merge_pending
        self.moving_only = lpf_window == "moving" and self.config.lpf
        self.pending = np.zeros(robots, dtype=np.int8)  # [robot] recall bits
        self.recalls: list[RecallRecord] = []
        # buffered samples, preallocated (a block never exceeds |W| samples)
        cap = self.config.window_len + 1
        self._t = np.zeros(cap, dtype=np.int64)  # [T] sample times (ns)
        fed = _FED if self.config.suppression_scope == Scope.all else (*_FED, "x", "y")
        kinds = {c: bool if c == "moving" else np.float64 for c in fed}
        self._cols = {c: np.zeros((cap, robots), dtype=t) for c, t in kinds.items()}  # [T, robot]
        self._present = np.zeros((cap, robots), dtype=bool)  # [T, robot]
        self._n = 0  # samples buffered
        self._due = 1
        self.queue = None if recall_slots is None else RecallQueue(recall_slots, recall_order)
        self.window = None if recall_slots is None else SeverityWindow(robots, self.config)

    def _next_due(self) -> int:
        """Samples until the earliest computation any channel can make (≥ 1)."""
        due = self.config.window_len
        for mon in self.monitors.values():
            left = mon.samples_until_due()
            if left is not None:
                due = min(due, left)
        return max(1, due)

    def _flush(self) -> list[tuple[str, Computation]]:
        """Feed the buffered samples; the computations per channel."""
        n = self._n
        if n == 0:
            return []
        t = self._t[:n].copy()  # [T]
        block = {c: a[:n].copy() for c, a in self._cols.items()}  # [T, robot]
        present = self._present[:n].copy()  # [T, robot]
        self._n = 0
        out: list[tuple[str, Computation]] = []
        for ch, mon in self.monitors.items():
            pres = present & block["moving"] if self.moving_only and ch == "motor" else present
            out.extend((ch, comp) for comp in mon.feed(t, block, pres))
        self._due = self._next_due()
        return out

    def decide(self, t_ns: int, sample: Sample) -> Sequence[Recall]:
        """Feed one sample, repair what the simulator repaired, recall detections."""
        lost = np.asarray(sample.lost, dtype=bool)  # [robot]
        comps: list[tuple[str, Computation]] = []
        if self.pending.any():  # (with nothing pending there is nothing to repair or clear)
            recalled = np.asarray(sample.recalled, dtype=bool)  # [robot]
            done = (self.pending > 0) & ~recalled & ~lost
            if done.any():
                comps.extend(self._flush())  # computations before the repair (none recall)
                for i in np.flatnonzero(done):
                    self._repair(int(i), int(self.pending[i]))
                self._due = self._next_due()
            self.pending[~recalled] = 0
        present = ~lost  # [robot]
        if self._n == self._t.shape[0]:
            comps.extend(self._flush())  # (never: a block ends within |W| samples)
        k = self._n
        self._t[k] = int(t_ns)
        for c, arr in self._cols.items():
            arr[k] = getattr(sample, c)
        self._present[k] = present
        self._n = k + 1
        if self.window is not None:
            self.window.push({c: getattr(sample, c) for c in self.window.cols}, present)
        if self._n >= self._due:
            comps.extend(self._flush())
        obits = self._oracle_bits(sample) if self.oracle else None
        if not comps and obits is None and not (self.queue and self.queue.waiting):
            return []
        bits = np.zeros(len(self.names), dtype=np.int8) if obits is None else obits
        diag: dict[int, str | None] = {}
        for ch, comp in comps:
            if comp.detected:
                j = self.names.index(comp.robot)
                bits[j] |= 1 if ch == Channel.motor else 2
                if ch == Channel.motor:
                    diag[j] = comp.diagnosis
        bits[~present] = 0
        if self.merge_pending:
            bits &= ~self.pending  # only channels not already pending
        else:
            bits[self.pending > 0] = 0
        if self.queue is not None:
            return self._queued(t_ns, sample, bits, diag, lost)
        return [self._recall(t_ns, sample, int(i), int(bits[i]), diag.get(int(i)))
                for i in np.flatnonzero(bits)]  # fmt: skip

    def _recall(self, t_ns: int, sample: Sample, i: int, bits: int, diagnosis: str | None,
                d_est: float = math.nan) -> Recall:  # fmt: skip
        """Recall robot ``i`` on the channels of ``bits`` now (record, repair or pend)."""
        channel = ("", "motor", "sensor", "all")[bits]
        self.recalls.append(
            RecallRecord(int(t_ns), i, channel, diagnosis, float(sample.d_l[i]),
                         float(sample.d_r[i]), float(sample.d_s[i]), d_est)
        )  # fmt: skip
        if self.instant:
            self._repair(i, bits)
            self._due = self._next_due()
        else:
            self.pending[i] |= bits
        return Recall(i, channel, self.instant)

    def _queued(self, t_ns: int, sample: Sample, bits: np.ndarray, diag: dict[int, str | None],
                lost: np.ndarray) -> list[Recall]:  # fmt: skip
        """With recall slots: join pending recalls now, queue the rest, serve free slots."""
        assert self.queue is not None and self.window is not None
        out = []
        for j in np.flatnonzero(bits):
            i = int(j)
            if self.pending[i]:  # already on its way: the new channel joins at once
                out.append(self._recall(t_ns, sample, i, int(bits[i]), diag.get(i)))
                continue
            chans = [c for c, b in ((Channel.motor, 1), (Channel.sensor, 2)) if bits[i] & b]
            est = min((self.window.d_est(i, c) for c in chans), key=_nan_last)
            self.queue.add(i, int(bits[i]), est, int(t_ns), diag.get(i))
        self.queue.drop(np.flatnonzero(lost))
        for i, b, est, dg in self.queue.serve(self.pending):
            out.append(self._recall(t_ns, sample, i, b, dg, est))
        return out

    def _oracle_bits(self, sample: Sample) -> np.ndarray | None:
        """Recall bits of the oracle channels (None when nobody is below its d0)."""
        bits = np.zeros(len(self.names), dtype=np.int8)  # [robot]
        d = sample.d_l, sample.d_r, sample.d_s
        if Channel.motor in self.oracle:
            bits |= below_d0(*d, self.oracle[Channel.motor])[0].astype(np.int8)
        if Channel.sensor in self.oracle:
            bits |= 2 * below_d0(*d, self.oracle[Channel.sensor])[1].astype(np.int8)
        return bits if bits.any() else None

    def _repair(self, i: int, bits: int) -> None:
        for ch, bit in ((Channel.motor, 1), (Channel.sensor, 2)):
            if bits & bit and ch in self.monitors:
                self.monitors[ch].repair(self.names[i], ch)


def _nan_last(x: float) -> float:
    """Sort key putting NaN (no estimate) after every number."""
    return x if math.isfinite(x) else math.inf


def _only(rep: Repertoire | None, channel: str) -> Repertoire | None:
    """The repertoire restricted to one channel (None when it holds no ŷ there)."""
    if rep is None or channel not in rep.channels or rep.size(channel) == 0:
        return None
    return Repertoire(
        order=rep.order,
        channels=(channel,),
        dims={channel: rep.dims[channel]},
        paratopes={channel: rep.paratopes[channel]},
        info={channel: rep.info[channel]},
        config_hash=rep.config_hash,
        encoding_hash=rep.encoding_hash,
        model_version=rep.model_version,
        config=rep.config,
    )


@dataclass
class AapdPolicyFactory:
    """Picklable ``(scenario, replicate) -> AapdPolicy`` for `aapd_tools.sim.simulate`.

    Keeps the policies it made (``made``) so the caller can read their recalls.
    """

    config: ModelConfig = field(default_factory=ModelConfig)
    repertoires: dict[str, Repertoire | None] = field(default_factory=dict)
    channels: tuple[str, ...] = (Channel.motor, Channel.sensor)
    instant: bool = False
    merge_pending: bool = True
    lpf_window: str = "all"
    oracle: dict[str, float] = field(default_factory=dict)
    recall_slots: int | None = None
    recall_order: str = "severity"
    made: dict[int, AapdPolicy] = field(default_factory=dict)

    def __call__(self, scenario: Scenario, replicate: int) -> AapdPolicy:
        """A fresh policy for one replicate."""
        pol = AapdPolicy(
            scenario.robots,
            config=self.config,
            repertoires=self.repertoires,
            channels=self.channels,
            instant=self.instant,
            merge_pending=self.merge_pending,
            lpf_window=self.lpf_window,
            oracle=self.oracle,
            recall_slots=self.recall_slots,
            recall_order=self.recall_order,
        )
        self.made[replicate] = pol
        return pol
