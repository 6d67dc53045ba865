"""The AAPD monitor: repertoires X, windows W and population dynamics, fed online.

One `Monitor` consumes samples in time order (`Monitor.step` for one sample of every
robot, `Monitor.feed` for a block of samples: the same code path); the offline pass
(`aapd_tools.model.detect.run_detection`) is this monitor fed from a recorded table, and the
closed-loop simulator feeds it live. Per robot and channel (docs/design.md §5):

- every l samples (non-overlapping blocks counted from the robot's first sample, or its
  last repair) the last block becomes a candidate paratope; it joins X with x = 0 unless
  a member has m(p_new, p_j; similarity) > u (A = p_new);
- the first computation happens when W is full (|W| samples), then every |W| samples
  (non-overlapping W); the candidate of the block that completes at a computation
  sample joins X before that computation;
- Eq. (2), one step per computation: ẋ_i = m(p_i, W_self)·(1 + k1·max_j m(p_i, ŷ_j))
  − k̂2·Σ_{j≠self} m(p_i, W_j) − k3, x_i ← x_i + ẋ_i; x_i < 0 is removed; max over an
  empty Y is 0; k̂2 = k2·9/N_others (``k2_reference`` = 9);
- detected while any x_i > F, held until the next computation.

Reading the state: `Monitor.next_computation` says per robot when a channel's next
computation is due (a scheduler feeds blocks up to it), `Monitor.snapshot` returns a
read-only copy of a channel's X (paratopes, ids, x, |X|) and flags.

Choices the paper does not make (written down here):

- the others whose W enters the sum are the robots present at this sample with a full W
  (in LPF mode on the motor channel: also moving). A computation that is due but has
  fewer than ``min_others`` such robots (``min_moving_others`` in LPF mode, where the
  robot itself must also be moving) is deferred to the first later sample where the
  condition holds; it then uses the latest |W| samples and the schedule restarts there.
- ``suppression_scope`` "range" / "nearest" (labelled variants, off by default) keep
  of those others only the ones near the robot at the computation sample
  (`aapd_tools.model.neighbours`; samples then need "x" and "y", held like the rest),
  and the deferral rule counts those; k̂2's N_others is their number.
- a sample value that is NaN is replaced by the robot's previous value (hold).
- the strongest population above F names the detection (``population_id``, ``x``)
  and its best-matching ŷ gives the diagnosis.
- ids of populations count per robot and channel from 0 and are never reused.
- a channel's ``stride`` (a labelled variant, off by default) computes every stride
  samples, once W is full, on the latest |W| samples (overlapping W), with each Eq. (2)
  step scaled by stride/|W|: the populations are held as x/(stride/|W|), so the kernels
  are unchanged, F is compared as F/(stride/|W|) and x is reported in the paper's units.
  The first computation since the start or a repair sees |W| new samples and takes a
  whole step, as the paper's does (a complete failure is caught at the same time).
- a channel's ``smooth`` (a labelled variant, off by default) replaces each normalised
  (and weighted) sample by the mean of it and the robot's previous smooth − 1 samples
  since its start or repair, before it enters W and paratopes (docs/decisions.md, "A
  dead wheel among ideal robots").
- a config naming a normal-behaviour repertoire Y_N (``normal_repertoire``, a labelled
  variant) adds its k_N term to Eq. (2) on each channel with ``kn`` > 0
  (`aapd_tools.model.normal`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np

from aapd_tools.errors import ModelError
from aapd_tools.model import kernels
from aapd_tools.model._channel import Above, Computation, _Channel
from aapd_tools.model.config import ModelConfig
from aapd_tools.model.custom import channel_columns, known
from aapd_tools.model.neighbours import suppressors
from aapd_tools.model.normal import open_normal
from aapd_tools.model.paratopes import normalise
from aapd_tools.model.repertoire import Repertoire
from aapd_tools.model.suppression import window_set
from aapd_tools.vocab import Channel, Engine, Reduce, Scope, choices, parse

__all__ = ["ENGINES", "Above", "Computation", "Monitor", "NextComputation", "Snapshot"]

#: "numba": compiled kernels with exact pruning (default); "numpy": the vectorised
#: reference without pruning (slow; for checking the kernels).
ENGINES = choices(Engine)


class NextComputation(NamedTuple):
    """When each robot's next computation on one channel is due (arrays [robot])."""

    channel: str
    active: np.ndarray  # bool: monitored on this channel (not left out by `exclude`)
    samples: np.ndarray  # int64: samples fed since the start or the last repair
    since: np.ndarray  # int64: samples since the last computation (or start / repair)
    due_in: np.ndarray  # int64: samples to the next due one; ≤ 0: due, waiting for others


class Snapshot(NamedTuple):
    """A read-only copy of one channel's state; per-robot tuples are in `Monitor.robots` order."""

    channel: str
    robots: tuple[str, ...]
    dims: tuple[str, ...]  # telemetry columns of the paratope dimensions
    active: np.ndarray  # [robot] bool: monitored on this channel
    detected: np.ndarray  # [robot] bool: detected at the latest computation
    n_populations: np.ndarray  # [robot] int64: |X|
    ids: tuple[np.ndarray, ...]  # per robot [|X|] int64 population ids
    xs: tuple[np.ndarray, ...]  # per robot [|X|] populations x_i
    paratopes: tuple[np.ndarray, ...]  # per robot [|X|, dim, l] normalised paratopes


def _frozen(a: np.ndarray) -> np.ndarray:
    out = np.array(a, copy=True)
    out.flags.writeable = False
    return out


class Monitor:
    """The AAPD model run online over a swarm (module docstring).

    Args:
        robots: robot ids, in the column order of the samples given to `step`/`feed`.
        config: model parameters.
        repertoire: learned Y (None: order 0). Checked against config and dims.
        channels: channels to run.
        dims: per channel, the telemetry columns used (default: `CHANNEL_COLUMNS`; the
            motor channel may drop "power").
        engine: "numba" (default) or "numpy" (reference, no pruning), `Engine`.

    Raises:
        ModelError: fewer than 2 robots, repeated ids, an unknown channel, or a
            repertoire that does not fit.
        ConfigError: an unknown engine.
    """

    def __init__(
        self,
        robots: Sequence[str],
        *,
        config: ModelConfig | None = None,
        repertoire: Repertoire | None = None,
        channels: Sequence[str] = (Channel.motor, Channel.sensor),
        dims: Mapping[str, Sequence[str]] | None = None,
        engine: str = Engine.numba,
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
        self.engine = parse(Engine, engine, "engine").value
        channels = [str(c) for c in channels]  # plain words (a Channel member is one)
        dims = dict(dims or {})
        for c in channels:
            if not known(self.config, c):
                msg = f"unknown channel {c!r} (motor, sensor or a channel file's)"
                raise ModelError(msg)
        self.dims = {c: tuple(dims.get(c, channel_columns(self.config, c))) for c in channels}
        if repertoire is not None:
            repertoire.check(self.config, channels, self.dims)
        self.repertoire = repertoire
        normal = open_normal(self.config, channels, self.dims)
        self._channels = {
            c: _Channel(c, self.dims[c], len(self.robots), self.config, repertoire, normal)
            for c in channels
        }
        self._index = {r: i for i, r in enumerate(self.robots)}
        self._cols = sorted({col for d in self.dims.values() for col in d})
        self._pos = () if self.config.suppression_scope == Scope.all else ("x", "y")
        self._last = {col: np.full(len(self.robots), np.nan) for col in (*self._cols, *self._pos)}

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
                "moving"; "x", "y" for a local ``suppression_scope``), each [robot].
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
                only in LPF mode; default all moving; "x", "y" in metres, needed only
                when ``suppression_scope`` is not "all").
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
        pos = []
        for col in self._pos:
            if col not in samples:
                scope = self.config.suppression_scope
                msg = f"sample has no {col!r} (needed by suppression_scope = {scope!r})"
                raise ModelError(msg)
            raw = np.array(samples[col], dtype=np.float64).reshape(n_t, n_r)
            pos.append(self._hold(col, raw, present))
        xy = np.stack(pos, axis=-1) if pos else None  # [T, robot, 2]
        enc = {
            name: np.stack([norm[c] for c in ch.dims], axis=-1)  # [T, robot, dim]
            for name, ch in self._channels.items()
        }
        for name, ch in self._channels.items():
            if ch.w is not None:  # ΔP weighting variant (`ChannelConfig.weights`)
                enc[name] = enc[name] * ch.w
        out: list[Computation] = []
        all_present = bool(present.all())
        t = 0
        while t < n_t:
            c = self._chunk(t, n_t, present, all_present)
            rows = present[t]
            robots = np.flatnonzero(rows)
            for name, ch in self._channels.items():
                sel = robots[ch.active[robots]]
                if sel.size:
                    vals = enc[name][t : t + c, sel, :].transpose(1, 2, 0)  # [robot, dim, c]
                    ch.append(vals, sel)
            t += c
            for ch in self._channels.values():
                at = None if xy is None else xy[t - 1]
                out.extend(self._boundary(ch, int(t_ns[t - 1]), rows, moving[t - 1], at))
        return out

    def repair(self, robot: str, channel: str | None = None) -> None:
        """A repaired robot starts afresh: clear its X and W (one channel or all)."""
        if robot not in self._index:
            msg = f"unknown robot {robot!r}"
            raise ModelError(msg)
        r = self._index[robot]
        names = [channel] if channel is not None else list(self._channels)
        for name in names:
            if name not in self._channels:
                msg = f"channel {name!r} is not monitored"
                raise ModelError(msg)
            self._channels[name].reset(r)

    def detected(self, channel: str) -> np.ndarray:
        """[robot] bool: detected at the latest computation of ``channel``."""
        return self._channel(channel).detected.copy()

    def n_populations(self, channel: str) -> np.ndarray:
        """[robot] int: |X| of each robot on ``channel``."""
        return self._channel(channel).count.copy()

    def next_computation(self, channel: str) -> NextComputation:
        """When each robot's next computation on ``channel`` is due (copies).

        A computation is due once |W| samples (``stride`` in that variant, with at least
        |W| since the start or a repair) have passed since the last one (or since the
        start or a repair); it happens at the first sample where enough other
        robots qualify (module docstring), so ``due_in`` ≤ 0 means it is waiting.
        """
        ch = self._channel(channel)
        due = self._due_in(ch)
        return NextComputation(
            ch.name, _frozen(ch.active), _frozen(ch.n), _frozen(ch.since), _frozen(due)
        )

    def samples_until_due(self, channel: str | None = None) -> int | None:
        """Samples until the earliest computation any active robot can make.

        Over ``channel`` (default: every monitored channel); ≤ 0 when one is already
        due; None when no robot is monitored there.
        """
        names = [channel] if channel is not None else list(self._channels)
        due: int | None = None
        for name in names:
            ch = self._channel(name)
            if ch.active.any():
                left = int(self._due_in(ch)[ch.active].min())
                due = left if due is None else min(due, left)
        return due

    def snapshot(self, channel: str) -> Snapshot:
        """A read-only copy of ``channel``'s state: X per robot, flags, |X|."""
        ch = self._channel(channel)
        n = [int(c) for c in ch.count]
        return Snapshot(
            ch.name,
            tuple(self.robots),
            ch.dims,
            _frozen(ch.active),
            _frozen(ch.detected),
            _frozen(ch.count),
            tuple(_frozen(ch.ids[r, :k]) for r, k in enumerate(n)),
            tuple(_frozen(ch.xs[r, :k] * ch.scale) for r, k in enumerate(n)),
            tuple(_frozen(ch.unweigh(ch.pops[r, :k])) for r, k in enumerate(n)),
        )

    def exclude(self, robot: str, channel: str) -> None:
        """Leave ``robot`` out of ``channel`` (no X, no W, no suppression)."""
        r = self._index[robot]
        ch = self._channels[channel]
        ch.reset(r)
        ch.active[r] = False

    # -- internals ----------------------------------------------------------------
    def _channel(self, name: str) -> _Channel:
        if name not in self._channels:
            msg = f"channel {name!r} is not monitored"
            raise ModelError(msg)
        return self._channels[name]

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

    def _due_in(self, ch: _Channel) -> np.ndarray:
        """[robot] samples until a computation is due: ``period`` since the last one and
        a full W (for the paper's config, |W| − since)."""
        cfg = self.config
        return np.maximum(cfg.period(ch.name) - ch.since, cfg.window_len - ch.n)

    def _chunk(self, t: int, n_t: int, present: np.ndarray, all_present: bool) -> int:
        """Samples to take at once: up to the next block or computation boundary."""
        c = n_t - t
        rows = present[t]
        cfg = self.config
        for ch in self._channels.values():
            sel = rows & ch.active
            if not sel.any():
                continue
            c = min(c, int((cfg.l - ch.n[sel] % cfg.l).min()))
            left = self._due_in(ch)[sel]
            if (left <= 0).any():  # a deferred computation: go sample by sample
                return 1
            c = min(c, int(left.min()))
        if not all_present and c > 1:
            same = np.all(present[t : t + c] == rows[None, :], axis=1)
            if not same.all():
                c = int(np.argmin(same))
        return max(c, 1)

    def _boundary(
        self,
        ch: _Channel,
        t_ns: int,
        rows: np.ndarray,
        moving: np.ndarray,
        xy: np.ndarray | None = None,
    ) -> list[Computation]:
        cfg = self.config
        sel = rows & ch.active
        sim = cfg.similarity
        use_max = cfg.similarity_reduce == Reduce.max
        lp = cfg.l
        # candidate paratopes of completed blocks (Eq. (1) u test, A = p_new)
        blocks = np.flatnonzero(sel & (ch.n % lp == 0) & (ch.n > 0))
        if blocks.size:
            ch.room()
            if self.engine == Engine.numba:
                kernels.admit_all(ch.buf, ch.pos, blocks.astype(np.int64), lp, ch.pops,
                                  ch.cpops, ch.xs, ch.ids, ch.count, ch.next_id, sim.s,
                                  sim.g, sim.k, cfg.u, cfg.joint, use_max)  # fmt: skip
            else:
                for r in blocks:
                    ch.admit_numpy(int(r))
        due = np.flatnonzero(sel & (self._due_in(ch) <= 0))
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
        comp = due[moving[due]] if ch.moving_rule else due
        full_idx = np.flatnonzero(full)
        mask = suppressors(comp, full_idx, xy, cfg)  # [comp, full] whose W enters the sum
        keep = mask.sum(axis=1) >= need  # others per computing robot
        comp, mask = comp[keep], mask[keep]
        if comp.size == 0:
            return []
        others = np.broadcast_to(full_idx, (comp.size, full_idx.size))
        optr = np.zeros(comp.size + 1, dtype=np.int64)
        np.cumsum(mask.sum(axis=1), out=optr[1:])
        oidx = others[mask].astype(np.int64)
        cc = ch.cfg
        k2hats = cc.k2 * cfg.k2_reference / np.diff(optr)
        if self.engine == Engine.numba:
            ws = window_set(windows, cwindows, cfg.l, cc.window.g)
            w, y = cc.window, cc.repertoire
            kernels.update_robots(
                comp.astype(np.int64), k2hats, optr, oidx, ch.pops, ch.cpops, ch.xs, ch.ids,
                ch.count, ch.y_known, ch.y_arg, ch.y_val, windows, cwindows, ws.dev, ws.sums,
                ws.phases, ws.tsums, ch.yt, ch.n_y, w.s, w.g, w.k, y.s, y.g, y.k, cc.k1, cc.k3,
                cfg.joint,
            )  # fmt: skip
        else:
            for i, r in enumerate(comp):
                ch.step_numpy(int(r), windows, oidx[optr[i] : optr[i + 1]], float(k2hats[i]))
        if ch.normal is not None:  # the Y_N term (`aapd_tools.model.normal`)
            ch.normal.apply(ch, comp, windows, cwindows, self.engine == Engine.numba)
        ch.first_step(comp)
        ch.since[comp] = 0
        return [ch.outcome(int(r), t_ns, self.robots[r]) for r in comp]
