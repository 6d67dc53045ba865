"""Per-channel state of the `Monitor` (private): W buffers, counters, X, Y lookups.

One `_Channel` holds every robot's state on one channel as batch arrays (robot first);
the monitor's public views of it are `Monitor.next_computation` and `Monitor.snapshot`.
The numpy reference engine's u test and Eq. (2) step work on it here; the compiled
engine's are `aapd_tools.model.kernels`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from aapd_tools.model import kernels
from aapd_tools.model.config import ModelConfig
from aapd_tools.model.matching import specificity_batch
from aapd_tools.model.normal import NormalDamping
from aapd_tools.model.paratopes import CHANNEL_COLUMNS
from aapd_tools.model.repertoire import Repertoire
from aapd_tools.vocab import Channel, Diagnosis, Label

__all__ = ["Above", "Computation"]


class Above(NamedTuple):
    """A population above Y's learning threshold at a computation (``y_f``, default F:
    the candidates of Y_(n+1))."""

    population_id: int
    x: float
    paratope: np.ndarray  # [dim, l] normalised
    y_best: int  # index of the best-matching ŷ, -1 if none has m > 0
    y_max: float


class Computation(NamedTuple):
    """The outcome of one Eq. (2) computation for one robot and channel."""

    t_ns: int
    robot: str
    channel: str
    detected: bool
    onset: bool
    n_populations: int
    population_id: int  # strongest population > F, -1 if none
    x: float  # its population, NaN if none
    diagnosis: str | None  # left/right/both/false-positive/undiagnosed/sensor, None if clear
    above: tuple[Above, ...]  # populations above y_f (default F): Y's candidates


class _Channel:
    """State of one channel for every robot: W buffers, counters, X."""

    def __init__(
        self,
        name: str,
        dims: tuple[str, ...],
        n_robots: int,
        config: ModelConfig,
        repertoire: Repertoire | None,
        normal: Repertoire | None = None,
    ) -> None:
        self.name = name
        self.dims = dims
        self.config = config
        self.cfg = config.channel(name)
        self.dim = len(dims)
        big = config.window_len
        self.buf = np.zeros((n_robots, self.dim, 2 * big))  # [robot, dim, 2|W|]
        self.pos = np.zeros(n_robots, dtype=np.int64)  # filled length of buf
        self.n = np.zeros(n_robots, dtype=np.int64)  # samples since start or repair
        self.since = np.zeros(n_robots, dtype=np.int64)  # samples since last computation
        cap = 16
        self.pops = np.zeros((n_robots, cap, self.dim, config.l))  # X paratopes
        self.cpops = np.zeros((n_robots, cap, self.dim, config.l + 1))  # prefix sums
        self.xs = np.zeros((n_robots, cap))  # populations
        self.ids = np.zeros((n_robots, cap), dtype=np.int64)
        # per population: max_j m(p_i, ŷ_j) and its argmax, once computed (fixed in a run)
        self.y_known = np.zeros((n_robots, cap), dtype=bool)
        self.y_arg = np.zeros((n_robots, cap), dtype=np.int64)
        self.y_val = np.zeros((n_robots, cap))
        self.count = np.zeros(n_robots, dtype=np.int64)  # |X| per robot
        self.next_id = np.zeros(n_robots, dtype=np.int64)
        self.detected = np.zeros(n_robots, dtype=bool)
        self.active = np.ones(n_robots, dtype=bool)
        self.moving_rule = config.lpf and name == Channel.motor
        n_y = repertoire.size(name) if repertoire is not None else 0
        if repertoire is not None and n_y:
            self.y = np.ascontiguousarray(repertoire.paratopes[name], dtype=np.float64)
            self.y_labels = repertoire.labels(name)
        else:
            self.y = np.zeros((1, self.dim, config.l))
            self.y_labels = np.array([], dtype=object)
        # ΔP weighting variant: samples and Y are pre-scaled per dimension, so Eq. (1)'s
        # residuals are weighted and the kernels stay unchanged; None = the paper's
        self.w = self.cfg.dim_weights(tuple(dims), CHANNEL_COLUMNS.get(name, tuple(dims)))
        if self.w is not None:
            self.y = np.ascontiguousarray(self.y * self.w[:, None])
        self.yt = kernels.rows_layout(self.y)  # [dim, l, n_y] for kernels.spec_rows
        self.n_y = n_y
        self.normal = self._damping(normal, n_robots)
        # computation stride variant: xs holds x / (stride/|W|), so Eq. (2)'s kernels take
        # unscaled steps; F is compared and x reported in the paper's units (1 = off).
        # A robot's first computation (since the start or a repair) sees |W| new samples
        # and takes a whole step: `first_step` scales its survivors by |W|/stride.
        self.scale = config.period(name) / config.window_len
        self.f_scaled = config.F / self.scale
        # Y's learning threshold (the y_f variant; None = F, the paper's)
        self.yf_scaled = self.f_scaled if config.y_f is None else config.y_f / self.scale
        self.fresh = np.ones(n_robots, dtype=bool)  # no computation since start / repair
        # smoothing variant: a trailing moving average of ``smooth`` samples over each
        # robot's own samples (since its start or repair); its last smooth − 1 samples
        # and how many of them are its own. 1 = off (the paper's).
        self.smooth = self.cfg.smooth
        self.tail = np.zeros((n_robots, self.dim, max(self.smooth - 1, 0)))
        self.tail_n = np.zeros(n_robots, dtype=np.int64)

    def _damping(self, normal: Repertoire | None, n_robots: int) -> NormalDamping | None:
        """The Y_N term of Eq. (2) (`aapd_tools.model.normal`), None when off."""
        cc = self.cfg
        if normal is None or cc.kn <= 0.0:
            return None
        yn = normal.paratopes.get(self.name, np.zeros((0, self.dim, self.config.l)))
        if self.w is not None:
            yn = yn * self.w[:, None]
        rp, w = cc.repertoire, cc.window
        sn = rp.s if cc.sn is None else cc.sn
        return NormalDamping(yn, cc.kn, sn, rp.g, rp.k, (w.s, w.g, w.k), self.config.joint,
                             n_robots)  # fmt: skip

    def unweigh(self, p: np.ndarray) -> np.ndarray:
        """A copy of paratope(s) ``p`` [..., dim, l] in unweighted normalised units."""
        return p.copy() if self.w is None else p / self.w[:, None]

    def reset(self, r: int) -> None:
        self.pos[r] = self.n[r] = self.since[r] = 0
        self.fresh[r] = True
        self.count[r] = 0
        self.y_known[r] = False
        self.detected[r] = False
        self.tail_n[r] = 0
        if self.normal is not None:
            self.normal.reset(r)

    def room(self) -> None:
        """Make room for one more member in every X (grow by doubling; the new half's
        zero pages are touched only when a member lands there)."""
        if int(self.count.max(initial=0)) < self.xs.shape[1]:
            return
        for name in ("pops", "cpops", "xs", "ids", "y_known", "y_arg", "y_val"):
            arr = getattr(self, name)
            grown = np.zeros((arr.shape[0], 2 * arr.shape[1], *arr.shape[2:]), arr.dtype)
            grown[:, : arr.shape[1]] = arr
            setattr(self, name, grown)

    def append(self, vals: np.ndarray, robots: np.ndarray) -> None:
        """Append ``vals`` [robot_sel, dim, c] for the robots ``robots``."""
        if self.smooth > 1:
            vals = self._smoothed(vals, robots)
        c = vals.shape[2]
        cap = self.buf.shape[2]
        big = cap // 2
        pos = self.pos[robots]
        if robots.size and np.all(pos == pos[0]) and pos[0] + c <= cap:
            p0 = int(pos[0])
            self.buf[robots, :, p0 : p0 + c] = vals
        else:
            for i, r in enumerate(robots):
                p = int(self.pos[r])
                if p + c > cap:
                    keep = min(p, big)
                    self.buf[r, :, :keep] = self.buf[r, :, p - keep : p]
                    self.pos[r] = p = keep
                self.buf[r, :, p : p + c] = vals[i]
        self.pos[robots] = self.pos[robots] + c
        self.n[robots] += c
        self.since[robots] += c

    def _smoothed(self, vals: np.ndarray, robots: np.ndarray) -> np.ndarray:
        """The smoothing variant: each new sample becomes the mean of it and the robot's
        previous smooth − 1 samples (fewer since its start or repair); keeps the tail."""
        h = self.smooth - 1
        n_r, _, c = vals.shape
        seq = np.concatenate([self.tail[robots], vals], axis=2)  # [r, dim, h + c]
        own = np.concatenate(
            [np.arange(h)[None, :] >= (h - self.tail_n[robots])[:, None], np.ones((n_r, c), bool)],
            axis=1,
        )  # [r, h + c]: a sample of the robot's own since its start or repair
        sums = np.cumsum(np.where(own[:, None, :], seq, 0.0), axis=2)
        sums = np.concatenate([np.zeros((n_r, self.dim, 1)), sums], axis=2)
        counts = np.concatenate([np.zeros((n_r, 1)), np.cumsum(own, axis=1)], axis=1)
        hi = h + 1 + np.arange(c)  # sample j averages seq[j : j + h + 1]
        lo = np.arange(c)
        out = (sums[:, :, hi] - sums[:, :, lo]) / (counts[:, hi] - counts[:, lo])[:, None, :]
        self.tail[robots] = seq[:, :, c:]
        self.tail_n[robots] = np.minimum(self.tail_n[robots] + c, h)
        return out

    def first_step(self, rows: np.ndarray) -> None:
        """Stride variant: the first computation of ``rows`` covers |W| new samples, a
        whole Eq. (2) step; every population was 0 before it, so scaling the survivors by
        |W|/stride is exact. Nothing for the paper's stride (|W|)."""
        if self.scale != 1.0:
            for r in rows[self.fresh[rows]]:
                self.xs[r, : self.count[r]] /= self.scale
        self.fresh[rows] = False

    def admit_numpy(self, r: int) -> None:
        """The u test with `specificity_batch` (reference engine)."""
        cfg, sim, lp = self.config, self.config.similarity, self.config.l
        pos = int(self.pos[r])
        p = np.ascontiguousarray(self.buf[r, :, pos - lp : pos])
        n = int(self.count[r])
        if n:
            m = specificity_batch(p[None], self.pops[r, :n], s=sim.s, g=sim.g, k=sim.k,
                                  joint=cfg.joint, reduce=cfg.similarity_reduce)  # fmt: skip
            if (m > cfg.u).any():
                return
        self.pops[r, n] = p
        self.cpops[r, n] = kernels.prefix(p)
        self.xs[r, n] = 0.0
        self.ids[r, n] = self.next_id[r]
        self.next_id[r] += 1
        self.count[r] = n + 1

    def update_numpy(
        self,
        r: int,
        windows: np.ndarray,
        others: np.ndarray,
        k2hat: float,
        y_best: np.ndarray,
        y_max: np.ndarray,
    ) -> np.ndarray:
        """Eq. (2) without pruning, with `specificity_batch` (the reference engine)."""
        cfg, cc = self.config, self.cfg
        n = int(self.count[r])
        p = self.pops[r, :n]  # [n, dim, l]
        w = cc.window
        m_self = specificity_batch(p, windows[r : r + 1], s=w.s, g=w.g, k=w.k, joint=cfg.joint)
        m_oth = specificity_batch(p, windows[others], s=w.s, g=w.g, k=w.k, joint=cfg.joint)
        supp = np.zeros(n)
        for j in range(m_oth.shape[1]):  # sequential, as the kernel sums
            supp += m_oth[:, j]
        if self.n_y:
            yp = cc.repertoire
            m_y = specificity_batch(p, self.y[: self.n_y], s=yp.s, g=yp.g, k=yp.k, joint=cfg.joint)
            yb = np.argmax(m_y, axis=1)
            ym = m_y[np.arange(n), yb]
            yb = np.where(ym > 0, yb, -1)
        else:
            yb = np.full(n, -1, dtype=np.int64)
            ym = np.zeros(n)
        x_new = self.xs[r, :n] + m_self[:, 0] * (1.0 + cc.k1 * ym) - k2hat * supp - cc.k3
        keep = x_new >= 0.0
        m = int(keep.sum())
        self.xs[r, :m] = x_new[keep]
        y_best[:m] = yb[keep]
        y_max[:m] = ym[keep]
        return keep

    def step_numpy(self, r: int, windows: np.ndarray, others: np.ndarray, k2hat: float) -> None:
        """Eq. (2) for robot r with the reference engine, then X compacted as the kernel does."""
        n = int(self.count[r])
        y_best = np.full(max(n, 1), -1, dtype=np.int64)
        y_max = np.zeros(max(n, 1))
        idx = np.flatnonzero(self.update_numpy(r, windows, others, k2hat, y_best, y_max))
        m = idx.size
        self.pops[r, :m] = self.pops[r, idx]
        self.cpops[r, :m] = self.cpops[r, idx]
        self.ids[r, :m] = self.ids[r, idx]
        self.y_arg[r, :m] = y_best[:m]
        self.y_val[r, :m] = y_max[:m]
        self.y_known[r, :m] = True
        self.y_known[r, m:] = False
        self.count[r] = m

    def outcome(self, r: int, t_ns: int, robot: str) -> Computation:
        """Robot r's computation just made: detection, onset, strongest population, diagnosis."""
        m = int(self.count[r])
        xs = self.xs[r, :m]
        above_idx = np.flatnonzero(xs > self.f_scaled)
        learn_idx = (
            above_idx if self.yf_scaled == self.f_scaled else np.flatnonzero(xs > self.yf_scaled)
        )
        yb, ym = self.y_arg[r, :m], self.y_val[r, :m]
        ids, pops, sc = self.ids[r], self.pops[r], self.scale
        above = tuple(
            Above(int(ids[i]), float(xs[i] * sc), self.unweigh(pops[i]), int(yb[i]), float(ym[i]))
            for i in learn_idx
        )
        detected = above_idx.size > 0
        onset = detected and not self.detected[r]
        self.detected[r] = detected
        if not detected:
            nan = float("nan")
            return Computation(t_ns, robot, self.name, False, False, m, -1, nan, None, above)
        best = above_idx[np.argmax(xs[above_idx])]
        pid, xv = int(self.ids[r, best]), float(xs[best] * self.scale)
        if self.name == Channel.sensor:
            diag = Diagnosis.sensor.value
        elif yb[best] >= 0 and ym[best] > 0.0:
            lab = str(self.y_labels[yb[best]])
            diag = lab if lab != Label.unlabelled else Diagnosis.undiagnosed.value
        else:
            diag = Diagnosis.undiagnosed.value
        return Computation(t_ns, robot, self.name, True, onset, m, pid, xv, diag, above)
