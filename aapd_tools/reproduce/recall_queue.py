"""Closed-loop recall slots: at most C robots on their way home, the rest queued.

The paper's closed loop sends every detected robot home at once (§Foraging Performance,
arXiv 2412.19942). Its §Future Work asks for severity estimates "such that robots at
greatest risk ... can be prioritised"; an order only matters when not everyone can go
at once, so this labelled option (off by default: `AapdPolicy`'s ``recall_slots=None``
is the paper's policy, bit for bit) limits the robots with a pending recall to C
(a base that repairs a few at a time) and queues the other detections:

- ``order="severity"``: the queued robot with the lowest ``d_est`` goes first (the
  model's own estimate of the detected channel's coefficient at its latest detected
  computation, `aapd_tools.model.severity`; both channels: the lower);
- ``order="detection"``: first detected first (the control: same slots, no severity).

Ties go to the earlier detection, then the lower robot index. A queued robot keeps its
place until it is recalled or lost; a later detection refreshes its ``d_est`` and adds
its channel. A detection on a robot already on its way joins that recall at once (no
slot needed), as without slots (`AapdPolicy` ``merge_pending``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from aapd_tools.errors import ConfigError
from aapd_tools.model.config import ModelConfig
from aapd_tools.model.severity import motor_d_est, sensor_d_est
from aapd_tools.vocab import Channel

__all__ = ["RECALL_ORDERS", "RecallQueue", "SeverityWindow"]

#: Orders a queue can serve in (module docstring).
RECALL_ORDERS = ("severity", "detection")


class SeverityWindow:
    """The last |W| samples of v, ω, γ, moving and presence, for `d_est` at a computation.

    A ring buffer [|W|, robot] per column, written once per sample (`push`); `d_est`
    reads the window ending at the newest sample, as `severity_of` reads the offline
    grid.
    """

    def __init__(self, robots: int, config: ModelConfig) -> None:
        self.config = config
        self.size = config.window_len
        self.cols = {
            c: np.zeros((self.size, robots), dtype=bool if c == "moving" else np.float64)
            for c in ("v", "omega", "gamma", "moving")
        }  # [|W|, robot]
        self.present = np.zeros((self.size, robots), dtype=bool)  # [|W|, robot]
        self.n = 0  # samples pushed

    def push(self, values: Mapping[str, np.ndarray], present: np.ndarray) -> None:
        """Add one sample (per-robot arrays)."""
        k = self.n % self.size
        for c, arr in self.cols.items():
            arr[k] = values[c]
        self.present[k] = present
        self.n += 1

    def _ordered(self, arr: np.ndarray) -> np.ndarray:
        """The buffer in time order (oldest first), only the samples pushed."""
        if self.n < self.size:
            return arr[: self.n]
        k = self.n % self.size
        return np.concatenate([arr[k:], arr[:k]])

    def d_est(self, robot: int, channel: str) -> float:
        """`d_est` of ``robot`` on ``channel`` over the window (NaN when undefined)."""
        if self.n == 0:
            return math.nan
        if channel == Channel.sensor:
            return sensor_d_est(self._ordered(self.cols["gamma"])[:, robot], self.config)
        pres = self._ordered(self.present)
        moving = self._ordered(self.cols["moving"]) & pres
        full = np.array(pres.all(axis=0), dtype=bool)
        full[robot] = False
        v, omega = self._ordered(self.cols["v"]), self._ordered(self.cols["omega"])
        return motor_d_est(v, omega, moving, robot, np.flatnonzero(full), self.config)


class RecallQueue:
    """Detections waiting for one of ``slots`` recall slots (module docstring).

    Args:
        slots: C, the most robots with a pending recall at once (≥ 1).
        order: ``"severity"`` (lowest d_est first) or ``"detection"``.
    """

    def __init__(self, slots: int, order: str) -> None:
        if isinstance(slots, bool) or not isinstance(slots, int) or slots < 1:
            msg = f"recall_slots must be an integer ≥ 1, got {slots!r}"
            raise ConfigError(msg)
        if order not in RECALL_ORDERS:
            msg = f"recall_order must be one of {RECALL_ORDERS}, got {order!r}"
            raise ConfigError(msg)
        self.slots = slots
        self.order = order
        # robot -> [bits, d_est, first detection time (ns), diagnosis]
        self.waiting: dict[int, list] = {}

    def add(self, robot: int, bits: int, d_est: float, t_ns: int, diagnosis: str | None) -> None:
        """Queue a detection (or refresh a queued robot's estimate and channels)."""
        est = d_est if math.isfinite(d_est) else 1.0  # no estimate: least urgent
        if robot in self.waiting:
            entry = self.waiting[robot]
            entry[0] |= bits
            entry[1] = est
            entry[3] = diagnosis if diagnosis is not None else entry[3]
        else:
            self.waiting[robot] = [bits, est, t_ns, diagnosis]

    def drop(self, robots: np.ndarray) -> None:
        """Forget queued robots that are lost (``robots``: indices)."""
        for i in robots:
            self.waiting.pop(int(i), None)

    def serve(self, pending: np.ndarray) -> list[tuple[int, int, float, str | None]]:
        """(robot, bits, d_est, diagnosis) to recall now, in serving order, removed from
        the queue; as many as slots are free given ``pending`` [robot] recall bits."""
        free = self.slots - int((pending > 0).sum())
        if free <= 0 or not self.waiting:
            return []

        def key(item: tuple[int, list]) -> tuple:
            i, (_, est, t, _) = item
            return (est, t, i) if self.order == "severity" else (t, i)

        chosen = sorted(self.waiting.items(), key=key)[:free]
        out = []
        for i, (bits, est, _, diag) in chosen:
            del self.waiting[i]
            out.append((i, bits, est, diag))
        return out
