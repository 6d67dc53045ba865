"""The normal-behaviour repertoire Y_N: a labelled variant, off by default (§Future Work).

The paper proposes "learned paratopes of normal behaviour to counterbalance the increase
in false positive detections" (§Future Work), "offsetting the additional stimulation
produced by ... learned models of faults with additional suppression corresponding to
learned models of normal behaviour" (§Degradation in a Single Robot). Here
(docs/decisions.md, "Normal-behaviour repertoire"):

- **Learning.** The training runs are run at order 0 with the learning threshold
  ``normal_f`` in place of F (`ModelConfig.normal_f`; default F). Every population that
  exceeds it, once (as a Y candidate, `aapd_tools.model.repertoire`), on a robot whose
  channel stays healthy for the whole run (motor min(d_l, d_r) > d0 at every sample,
  sensor d_S > d0; a robot without ground truth is not known healthy) is a
  candidate ŷ^N: the false and near-false positives of normal behaviour. A degrading
  robot is never a source, not even above d0, so Y_N holds nothing of a fault's onset.
  Candidates are offered strongest first (x descending, then run, time, robot) to the
  u test of the Y admission (m(p, ŷ^N) > u drops it, `build_repertoire`), and Y_N keeps
  the first ``normal_max`` admitted per channel.
- **Damping, Eq. (2).** With Y_N and a channel's ``kn`` = k_N > 0 the stimulation term
  becomes m(p_i, W_self)·(1 + k1·max_j m(p_i, ŷ_j) − k_N·max_j m(p_i, ŷ^N_j)), the match
  with the channel's repertoire g, k and s = ``sn`` (default the repertoire's). The
  compiled and reference engines compute the paper's step; `NormalDamping.apply` then
  subtracts k_N·g_i·m(p_i, W_self) from each survivor with a match g_i > 0 and removes
  those that fall below 0. As the term only lowers x, every population the engine
  removed would be removed with it: the result is Eq. (2) with the term, exactly.
  g_i depends on p_i only, so it is computed once per population (kept by id).

Learning is `aapd_tools.model.training.learn_normal`. Y_N is a `Repertoire` of kind
"normal" (order 0; Parquet as a Y). A config names it
(`ModelConfig.normal_repertoire`), so every path that runs a config (detect in every
form, streaming, the closed loop, reproduce, tune) runs the variant.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from aapd_tools.errors import ModelError
from aapd_tools.model import kernels
from aapd_tools.model.config import ModelConfig
from aapd_tools.model.matching import specificity_batch
from aapd_tools.model.repertoire import KIND_NORMAL, Candidate, Repertoire, build_repertoire
from aapd_tools.vocab import Channel

__all__ = [
    "NormalDamping",
    "build_normal",
    "healthy_robots",
    "load_normal",
    "open_normal",
]

_BOTH = (Channel.motor.value, Channel.sensor.value)


def healthy_robots(table: pd.DataFrame, channel: str, d0: float = 0.75) -> set[str]:
    """Robots whose ``channel`` coefficient stays > d0 at every sample of ``table``.

    Motor: min(d_l, d_r); sensor: d_s. A robot with a missing value is not healthy.
    """
    cols = ("d_l", "d_r") if channel == Channel.motor else ("d_s",)
    robots = table["robot"].astype(str).to_numpy()
    ok = np.ones(len(table), dtype=bool)
    for c in cols:
        vals = table[c].to_numpy(dtype=np.float64, na_value=np.nan) if c in table else None
        ok &= np.zeros(len(table), dtype=bool) if vals is None else vals > d0  # NaN: False
    per = pd.Series(ok).groupby(robots).all()
    return {str(r) for r, good in per.items() if good}


def build_normal(
    candidates: Sequence[Candidate],
    *,
    config: ModelConfig,
    channels: Sequence[str],
    dims: dict[str, tuple[str, ...]],
    d0: float = 0.75,
) -> Repertoire:
    """Y_N from healthy candidates: strongest first through the u test, at most
    ``config.normal_max`` per channel (module docstring)."""
    ranked = sorted(candidates, key=lambda c: -c.x)  # stable: ties keep run, time, robot
    channels = tuple(c for c in channels if c in dims)
    rep = build_repertoire(ranked, order=1, config=config, channels=channels, dims=dims, d0=d0)
    cap = config.normal_max
    paratopes = {c: a[:cap].copy() for c, a in rep.paratopes.items()}
    info = {c: df.iloc[:cap].reset_index(drop=True) for c, df in rep.info.items()}
    return dataclasses.replace(rep, order=0, kind=KIND_NORMAL, paratopes=paratopes, info=info)


@functools.lru_cache(maxsize=8)
def _load_cached(path: str, mtime_ns: int, size: int) -> Repertoire:
    return Repertoire.load(path)


def load_normal(path: str | Path) -> Repertoire:
    """Read a Y_N file (cached per path and modification time).

    Raises:
        ModelError: unreadable, not a repertoire, or a Y_n rather than a Y_N.
    """
    p = Path(path)
    try:
        st = p.stat()
    except OSError as err:
        msg = f"normal_repertoire {p}: cannot read ({err.strerror or err})"
        raise ModelError(msg) from err
    rep = _load_cached(str(p), st.st_mtime_ns, st.st_size)
    if rep.kind != KIND_NORMAL:
        msg = f"normal_repertoire {p}: a learned Y_{rep.order}, not a normal-behaviour Y_N"
        raise ModelError(msg)
    return rep


def open_normal(
    config: ModelConfig, channels: Sequence[str], dims: Mapping[str, Sequence[str]]
) -> Repertoire | None:
    """The Y_N a monitor of ``config`` runs with (None: the variant is off).

    Read only when the config names one and a channel's ``kn`` > 0; checked against the
    encoding, channels and dimensions of those channels.

    Raises:
        ModelError: unreadable, not a Y_N, or a Y_N that does not fit.
    """
    if not config.normal_repertoire:
        return None
    damped = [str(c) for c in channels if config.channel(str(c)).kn > 0.0]
    if not damped:
        return None
    rep = load_normal(config.normal_repertoire)
    try:
        rep.check_encoding(config, damped, dims)
    except ModelError as err:
        msg = f"normal_repertoire {config.normal_repertoire}: {err}"
        raise ModelError(msg) from err
    return rep


class NormalDamping:
    """The k_N term of Eq. (2) for one channel (module docstring).

    Args:
        yn: Y_N's paratopes of the channel [n, dim, l], in the monitor's (weighted) units.
        kn: k_N; sn: s of m(p, ŷ^N); g, k: the repertoire's; s_w, g_w, k_w: m(p, W)'s.
        n_robots: robots of the channel.
    """

    def __init__(self, yn: np.ndarray, kn: float, sn: float, g: int, k: int,
                 window: tuple[float, int, int], joint: bool, n_robots: int) -> None:  # fmt: skip
        self.yn = np.ascontiguousarray(yn, dtype=np.float64)
        self.ynt = kernels.rows_layout(self.yn)  # [dim, l, n] for kernels.spec_rows
        self.kn, self.sn, self.g, self.k = kn, sn, g, k
        self.window = window
        self.joint = joint
        self.best: list[dict[int, float]] = [{} for _ in range(n_robots)]  # id -> max m

    def reset(self, r: int) -> None:
        """Robot r starts afresh (repair): forget its populations."""
        self.best[r].clear()

    def apply(self, ch, rows: np.ndarray, windows: np.ndarray, cwindows: np.ndarray,
              compiled: bool = True) -> None:  # fmt: skip
        """Subtract k_N·g_i·m(p_i, W_self) from the survivors of ``rows``' computation.

        ``ch`` is the `_Channel` (its X compacted in place); ``windows`` [robot, dim, |W|]
        and their prefix sums ``cwindows``; ``compiled``: the numba kernels' Eq. (1)
        (`kernels.spec_one`, `kernels.spec_rows`), else the numpy reference's.
        """
        for r in (int(x) for x in rows):
            n = int(ch.count[r])
            ids = ch.ids[r, :n]
            known = self.best[r]
            new = [i for i in range(n) if int(ids[i]) not in known]
            if new:
                known.update(zip((int(ids[i]) for i in new), self._best(ch, r, new, compiled),
                                 strict=True))  # fmt: skip
            g = np.array([known[int(i)] for i in ids], dtype=np.float64)
            self.best[r] = {int(i): known[int(i)] for i in ids}
            hit = np.flatnonzero(g > 0.0)
            if hit.size == 0:
                continue
            ms = self._self(ch, r, hit, windows, cwindows, compiled)
            ch.xs[r, hit] = ch.xs[r, hit] - self.kn * g[hit] * ms
            keep = np.flatnonzero(ch.xs[r, :n] >= 0.0)
            if keep.size == n:
                continue
            m_keep = keep.size
            for name in ("pops", "cpops", "xs", "ids", "y_arg", "y_val", "y_known"):
                arr = getattr(ch, name)
                arr[r, :m_keep] = arr[r, keep]
            ch.y_known[r, m_keep:] = False
            ch.count[r] = m_keep
            for pid in set(self.best[r]) - {int(i) for i in ch.ids[r, :m_keep]}:
                del self.best[r][pid]

    def _best(self, ch, r: int, new: list[int], compiled: bool) -> list[float]:
        """max_j m(p_i, ŷ^N_j) of robot r's populations ``new`` (0 for an empty Y_N)."""
        n_yn = self.yn.shape[0]
        if n_yn == 0:
            return [0.0] * len(new)
        if not compiled:
            m = specificity_batch(ch.pops[r, new], self.yn, s=self.sn, g=self.g, k=self.k,
                                  joint=self.joint)  # fmt: skip
            return m.max(axis=1).tolist()
        out = np.empty(n_yn)
        best = []
        for i in new:
            kernels.spec_rows(ch.pops[r, i], self.ynt, n_yn, self.sn, self.g, self.k,
                              self.joint, out)  # fmt: skip
            best.append(float(out.max()))
        return best

    def _self(self, ch, r, hit, windows, cwindows, compiled: bool) -> np.ndarray:
        """m(p_i, W_self) of robot r's populations ``hit``, as the engine computes it."""
        s_w, g_w, k_w = self.window
        if not compiled:
            return specificity_batch(ch.pops[r, hit], windows[r : r + 1], s=s_w, g=g_w, k=k_w,
                                     joint=self.joint)[:, 0]  # fmt: skip
        return np.array([
            kernels.spec_one(windows[r], ch.pops[r, i], cwindows[r], ch.cpops[r, i], s_w, g_w,
                             k_w, self.joint, False)
            for i in hit
        ])  # fmt: skip
