"""The AAPD monitor: repertoires X, windows W and population dynamics, fed online.

One `Monitor` consumes samples in time order (`Monitor.step` for one sample of every
robot, `Monitor.feed` for a block of samples: the same code path); the offline pass
(`aapd_tools.model.detect.detect`) is this monitor fed from a recorded table, and the
closed-loop simulator feeds it live. Per robot and channel (DESIGN.md §5):

- every l samples (non-overlapping blocks counted from the robot's first sample, or its
  last repair) the last block becomes a candidate paratope; it joins X with x = 0 unless
  a member has m(p_new, p_j; similarity) > u (A = p_new);
- the first computation happens when W is full (|W| samples), then every |W| samples
  (non-overlapping W); the candidate of the block that completes at a computation
  sample joins X before that computation;
- equ:ok, one step per computation: ẋ_i = m(p_i, W_self)·(1 + k1·max_j m(p_i, ŷ_j))
  − k̂2·Σ_{j≠self} m(p_i, W_j) − k3, x_i ← x_i + ẋ_i; x_i < 0 is removed; max over an
  empty Y is 0; k̂2 = k2·9/N_others (``k2_reference`` = 9);
- detected while any x_i > F, held until the next computation.

Choices the paper does not make (written down here):

- the others whose W enters the sum are the robots present at this sample with a full W
  (in LPF mode on the motor channel: also moving). A computation that is due but has
  fewer than ``min_others`` such robots (``min_moving_others`` in LPF mode, where the
  robot itself must also be moving) is deferred to the first later sample where the
  condition holds; it then uses the latest |W| samples and the schedule restarts there.
- a sample value that is NaN is replaced by the robot's previous value (hold).
- the strongest population above F names the detection (``population_id``, ``x``)
  and its best-matching ŷ gives the diagnosis.
- ids of populations count per robot and channel from 0 and are never reused.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np

from aapd_tools.errors import ModelError
from aapd_tools.model import kernels
from aapd_tools.model.config import ModelConfig
from aapd_tools.model.matching import specificity_batch
from aapd_tools.model.paratopes import CHANNEL_COLUMNS, normalise
from aapd_tools.model.repertoire import Repertoire

__all__ = ["ENGINES", "Above", "Computation", "Monitor"]

#: "numba": compiled kernels with exact pruning (default); "numpy": the vectorised
#: reference without pruning (slow; for checking the kernels).
ENGINES = ("numba", "numpy")


class Above(NamedTuple):
    """A population above F at a computation."""

    population_id: int
    x: float
    paratope: np.ndarray  # [dim, l] normalised
    y_best: int  # index of the best-matching ŷ, -1 if none has m > 0
    y_max: float


class Computation(NamedTuple):
    """The outcome of one equ:ok computation for one robot and channel."""

    t_ns: int
    robot: str
    channel: str
    detected: bool
    onset: bool
    n_populations: int
    population_id: int  # strongest population > F, -1 if none
    x: float  # its population, NaN if none
    diagnosis: str | None  # left/right/both/false-positive/undiagnosed/sensor, None if clear
    above: tuple[Above, ...]


class _Channel:
    """State of one channel for every robot: W buffers, counters, X."""

    def __init__(
        self,
        name: str,
        dims: tuple[str, ...],
        n_robots: int,
        config: ModelConfig,
        repertoire: Repertoire | None,
    ) -> None:
        self.name = name
        self.dims = dims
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
        self.moving_rule = config.lpf and name == "motor"
        n_y = repertoire.size(name) if repertoire is not None else 0
        if repertoire is not None and n_y:
            self.y = np.ascontiguousarray(repertoire.paratopes[name], dtype=np.float64)
            self.y_labels = repertoire.labels(name)
        else:
            self.y = np.zeros((1, self.dim, config.l))
            self.y_labels = np.array([], dtype=object)
        self.yt = kernels.rows_layout(self.y)  # [dim, l, n_y] for kernels.spec_rows
        self.n_y = n_y

    def reset(self, r: int) -> None:
        self.pos[r] = self.n[r] = self.since[r] = 0
        self.count[r] = 0
        self.y_known[r] = False
        self.detected[r] = False

    def room(self) -> None:
        """Make room for one more member in every X (grow by doubling)."""
        if int(self.count.max(initial=0)) < self.xs.shape[1]:
            return
        for name in ("pops", "cpops", "xs", "ids", "y_known", "y_arg", "y_val"):
            arr = getattr(self, name)
            setattr(self, name, np.concatenate([arr, np.zeros_like(arr)], axis=1))

    def append(self, vals: np.ndarray, robots: np.ndarray) -> None:
        """Append ``vals`` [robot_sel, dim, c] for the robots ``robots``."""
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


class Monitor:
    """The AAPD model run online over a swarm (module docstring).

    Args:
        robots: robot ids, in the column order of the samples given to `step`/`feed`.
        config: model parameters.
        repertoire: learned Y (None: order 0). Checked against config and dims.
        channels: channels to run.
        dims: per channel, the telemetry columns used (default: `CHANNEL_COLUMNS`; the
            motor channel may drop "power").
        engine: "numba" (default) or "numpy" (reference, no pruning).
    """

    def __init__(
        self,
        robots: Sequence[str],
        *,
        config: ModelConfig | None = None,
        repertoire: Repertoire | None = None,
        channels: Sequence[str] = ("motor", "sensor"),
        dims: Mapping[str, Sequence[str]] | None = None,
        engine: str = "numba",
    ) -> None:
        self.config = config or ModelConfig()
        self.robots = [str(r) for r in robots]
        if len(set(self.robots)) != len(self.robots):
            msg = "robot ids must be unique"
            raise ModelError(msg)
        if len(self.robots) < 2:
            msg = (
                f"the AAPD model needs at least 2 robots (suppression compares a robot "
                f"with the others), got {len(self.robots)}"
            )
            raise ModelError(msg)
        if engine not in ENGINES:
            msg = f"engine must be one of {ENGINES}, got {engine!r}"
            raise ModelError(msg)
        self.engine = engine
        dims = dict(dims or {})
        self.dims = {c: tuple(dims.get(c, CHANNEL_COLUMNS.get(c, ()))) for c in channels}
        for c in channels:
            if c not in CHANNEL_COLUMNS:
                msg = f"unknown channel {c!r} (motor or sensor)"
                raise ModelError(msg)
        if repertoire is not None:
            repertoire.check(self.config, channels, self.dims)
        self.repertoire = repertoire
        self.channels = {
            c: _Channel(c, self.dims[c], len(self.robots), self.config, repertoire)
            for c in channels
        }
        self._index = {r: i for i, r in enumerate(self.robots)}
        self._cols = sorted({col for d in self.dims.values() for col in d})
        self._last = {col: np.full(len(self.robots), np.nan) for col in self._cols}

    # -- public -----------------------------------------------------------------
    def step(
        self,
        t_ns: int,
        sample: Mapping[str, np.ndarray],
        present: np.ndarray | None = None,
    ) -> list[Computation]:
        """Consume one sample of every robot.

        Args:
            t_ns: sample time (ns).
            sample: raw telemetry values per column ("v", "omega", "power", "gamma",
                "moving"), each [robot].
            present: [robot] bool, robots that have a sample now (default all).

        Returns:
            The computations that happened at this sample.
        """
        block = {k: np.asarray(v)[None, :] for k, v in sample.items()}
        pres = None if present is None else np.asarray(present, dtype=bool)[None, :]
        return self.feed(np.array([t_ns], dtype=np.int64), block, pres)

    def feed(
        self,
        t_ns: np.ndarray,
        samples: Mapping[str, np.ndarray],
        present: np.ndarray | None = None,
    ) -> list[Computation]:
        """Consume a block of samples in time order (same result as `step` per sample).

        Args:
            t_ns: [T] sample times (ns), increasing.
            samples: raw values per column, each [T, robot] ("moving" bool, needed
                only in LPF mode; default all moving).
            present: [T, robot] bool (default all present).

        Returns:
            The computations in the block, in time order.
        """
        t_ns = np.asarray(t_ns, dtype=np.int64)
        n_t, n_r = t_ns.shape[0], len(self.robots)
        if present is None:
            present = np.ones((n_t, n_r), dtype=bool)
        moving = np.asarray(samples.get("moving", np.ones((n_t, n_r), dtype=bool)), dtype=bool)
        norm = {}
        for col in self._cols:
            if col not in samples:
                msg = f"sample has no {col!r} (needed by the {self._needs(col)} channel)"
                raise ModelError(msg)
            raw = np.array(samples[col], dtype=np.float64).reshape(n_t, n_r)
            raw = self._hold(col, raw, present)
            norm[col] = normalise(col, raw, self.config)
        enc = {
            name: np.stack([norm[c] for c in ch.dims], axis=-1)  # [T, robot, dim]
            for name, ch in self.channels.items()
        }
        out: list[Computation] = []
        all_present = bool(present.all())
        t = 0
        while t < n_t:
            c = self._chunk(t, n_t, present, all_present)
            rows = present[t]
            robots = np.flatnonzero(rows)
            for name, ch in self.channels.items():
                sel = robots[ch.active[robots]]
                if sel.size:
                    vals = enc[name][t : t + c, sel, :].transpose(1, 2, 0)  # [robot, dim, c]
                    ch.append(vals, sel)
            t += c
            for ch in self.channels.values():
                out.extend(self._boundary(ch, int(t_ns[t - 1]), rows, moving[t - 1]))
        return out

    def repair(self, robot: str, channel: str | None = None) -> None:
        """A repaired robot starts afresh: clear its X and W (one channel or all)."""
        if robot not in self._index:
            msg = f"unknown robot {robot!r}"
            raise ModelError(msg)
        r = self._index[robot]
        names = [channel] if channel is not None else list(self.channels)
        for name in names:
            if name not in self.channels:
                msg = f"channel {name!r} is not monitored"
                raise ModelError(msg)
            self.channels[name].reset(r)

    def detected(self, channel: str) -> np.ndarray:
        """[robot] bool: detected at the latest computation of ``channel``."""
        return self.channels[channel].detected.copy()

    def n_populations(self, channel: str) -> np.ndarray:
        """[robot] int: |X| of each robot on ``channel``."""
        return self.channels[channel].count.copy()

    def exclude(self, robot: str, channel: str) -> None:
        """Leave ``robot`` out of ``channel`` (no X, no W, no suppression)."""
        r = self._index[robot]
        ch = self.channels[channel]
        ch.reset(r)
        ch.active[r] = False

    # -- internals ----------------------------------------------------------------
    def _needs(self, col: str) -> str:
        return " and ".join(c for c, d in self.dims.items() if col in d)

    def _hold(self, col: str, raw: np.ndarray, present: np.ndarray) -> np.ndarray:
        last = self._last[col]
        if np.isnan(raw).any() or not present.all():
            raw = raw.copy()
            for t in range(raw.shape[0]):
                row = raw[t]
                bad = np.isnan(row)
                row[bad] = last[bad]
                upd = present[t] & ~np.isnan(row)
                last[upd] = row[upd]
        else:
            last[:] = raw[-1]
        return raw

    def _chunk(self, t: int, n_t: int, present: np.ndarray, all_present: bool) -> int:
        """Samples to take at once: up to the next block or computation boundary."""
        c = n_t - t
        rows = present[t]
        cfg = self.config
        for ch in self.channels.values():
            sel = rows & ch.active
            if not sel.any():
                continue
            c = min(c, int((cfg.l - ch.n[sel] % cfg.l).min()))
            left = cfg.window_len - ch.since[sel]
            if (left <= 0).any():  # a deferred computation: go sample by sample
                return 1
            c = min(c, int(left.min()))
        if not all_present and c > 1:
            same = np.all(present[t : t + c] == rows[None, :], axis=1)
            if not same.all():
                c = int(np.argmin(same))
        return max(c, 1)

    def _boundary(
        self, ch: _Channel, t_ns: int, rows: np.ndarray, moving: np.ndarray
    ) -> list[Computation]:
        cfg = self.config
        sel = rows & ch.active
        sim = cfg.similarity
        use_max = cfg.similarity_reduce == "max"
        lp = cfg.l
        # candidate paratopes of completed blocks (equ:ok_spec u test, A = p_new)
        blocks = np.flatnonzero(sel & (ch.n % lp == 0) & (ch.n > 0))
        if blocks.size:
            ch.room()
            if self.engine == "numba":
                kernels.admit_all(ch.buf, ch.pos, blocks.astype(np.int64), lp, ch.pops,
                                  ch.cpops, ch.xs, ch.ids, ch.count, ch.next_id, sim.s,
                                  sim.g, sim.k, cfg.u, cfg.joint, use_max)  # fmt: skip
            else:
                for r in blocks:
                    self._admit_numpy(ch, int(r))
        due = np.flatnonzero(sel & (ch.since >= cfg.window_len))
        if due.size == 0:
            return []
        big = cfg.window_len
        full = sel & (ch.n >= big)
        if ch.moving_rule:
            full = full & moving
        need = cfg.min_moving_others if ch.moving_rule else cfg.min_others
        windows = np.zeros((len(self.robots), ch.dim, big))  # [robot, dim, |W|]
        need_w = full.copy()
        need_w[due] = True
        for r in np.flatnonzero(need_w):
            pos = int(ch.pos[r])
            windows[r] = ch.buf[r, :, pos - big : pos]
        cwindows = kernels.prefix(windows)
        out = []
        for r in due:
            if ch.moving_rule and not moving[r]:
                continue
            others = np.flatnonzero(full)
            others = others[others != r]
            if others.size < need:
                continue
            out.append(self._compute(ch, int(r), t_ns, windows, cwindows, others))
            ch.since[r] = 0
        return out

    def _compute(
        self,
        ch: _Channel,
        r: int,
        t_ns: int,
        windows: np.ndarray,
        cwindows: np.ndarray,
        others: np.ndarray,
    ) -> Computation:
        cfg = self.config
        cc = ch.cfg
        n = int(ch.count[r])
        k2hat = cc.k2 * cfg.k2_reference / others.size
        y_best = np.full(max(n, 1), -1, dtype=np.int64)
        y_max = np.zeros(max(n, 1))
        if self.engine == "numba":
            keep = kernels.update(
                ch.pops[r], ch.cpops[r], ch.xs[r], n, windows, cwindows, r,
                others.astype(np.int64), ch.yt, ch.n_y,
                cc.window.s, cc.window.g, cc.window.k,
                cc.repertoire.s, cc.repertoire.g, cc.repertoire.k,
                cc.k1, k2hat, cc.k3, cfg.joint, True, ch.y_known[r], ch.y_arg[r],
                ch.y_val[r], y_best, y_max,
            )  # fmt: skip
        else:
            keep = self._update_numpy(ch, r, windows, others, k2hat, y_best, y_max)
        idx = np.flatnonzero(keep)
        m = idx.size
        ch.pops[r, :m] = ch.pops[r, idx]
        ch.cpops[r, :m] = ch.cpops[r, idx]
        ch.ids[r, :m] = ch.ids[r, idx]
        ch.y_arg[r, :m] = y_best[:m]
        ch.y_val[r, :m] = y_max[:m]
        ch.y_known[r, :m] = True
        ch.y_known[r, m:] = False
        ch.count[r] = m
        xs = ch.xs[r, :m]
        above_idx = np.flatnonzero(xs > cfg.F)
        yb, ym = y_best[:m], y_max[:m]
        above = tuple(
            Above(int(ch.ids[r, i]), float(xs[i]), ch.pops[r, i].copy(), int(yb[i]), float(ym[i]))
            for i in above_idx
        )
        detected = above_idx.size > 0
        onset = detected and not ch.detected[r]
        ch.detected[r] = detected
        if detected:
            best = above_idx[np.argmax(xs[above_idx])]
            pid, xv = int(ch.ids[r, best]), float(xs[best])
            if ch.name == "sensor":
                diag = "sensor"
            elif yb[best] >= 0 and ym[best] > 0.0:
                lab = str(ch.y_labels[yb[best]])
                diag = lab if lab != "unlabelled" else "undiagnosed"
            else:
                diag = "undiagnosed"
        else:
            pid, xv, diag = -1, float("nan"), None
        return Computation(t_ns, self.robots[r], ch.name, detected, onset, m, pid, xv, diag, above)

    def _admit_numpy(self, ch: _Channel, r: int) -> None:
        """The u test with `specificity_batch` (reference engine)."""
        cfg, sim, lp = self.config, self.config.similarity, self.config.l
        pos = int(ch.pos[r])
        p = np.ascontiguousarray(ch.buf[r, :, pos - lp : pos])
        n = int(ch.count[r])
        if n:
            m = specificity_batch(p[None], ch.pops[r, :n], s=sim.s, g=sim.g, k=sim.k,
                                  joint=cfg.joint, reduce=cfg.similarity_reduce)  # fmt: skip
            if (m > cfg.u).any():
                return
        ch.pops[r, n] = p
        ch.cpops[r, n] = kernels.prefix(p)
        ch.xs[r, n] = 0.0
        ch.ids[r, n] = ch.next_id[r]
        ch.next_id[r] += 1
        ch.count[r] = n + 1

    def _update_numpy(
        self,
        ch: _Channel,
        r: int,
        windows: np.ndarray,
        others: np.ndarray,
        k2hat: float,
        y_best: np.ndarray,
        y_max: np.ndarray,
    ) -> np.ndarray:
        """equ:ok without pruning, with `specificity_batch` (the reference engine)."""
        cfg, cc = self.config, ch.cfg
        n = int(ch.count[r])
        p = ch.pops[r, :n]  # [n, dim, l]
        w = cc.window
        m_self = specificity_batch(p, windows[r : r + 1], s=w.s, g=w.g, k=w.k, joint=cfg.joint)
        m_oth = specificity_batch(p, windows[others], s=w.s, g=w.g, k=w.k, joint=cfg.joint)
        supp = np.zeros(n)
        for j in range(m_oth.shape[1]):  # sequential, as the kernel sums
            supp += m_oth[:, j]
        if ch.n_y:
            yp = cc.repertoire
            m_y = specificity_batch(p, ch.y[: ch.n_y], s=yp.s, g=yp.g, k=yp.k, joint=cfg.joint)
            yb = np.argmax(m_y, axis=1)
            ym = m_y[np.arange(n), yb]
            yb = np.where(ym > 0, yb, -1)
        else:
            yb = np.full(n, -1, dtype=np.int64)
            ym = np.zeros(n)
        x_new = ch.xs[r, :n] + m_self[:, 0] * (1.0 + cc.k1 * ym) - k2hat * supp - cc.k3
        keep = x_new >= 0.0
        m = int(keep.sum())
        ch.xs[r, :m] = x_new[keep]
        y_best[:m] = yb[keep]
        y_max[:m] = ym[keep]
        return keep
