"""Learned repertoires Y: build Y_(n+1) from order-n detections, save and load.

What a repertoire is and how its ŷ are admitted: docs/design.md §5.

Every paratope whose population exceeds F in an order-n run (true or false positive) is
a candidate; it joins Y_(n+1) unless Y already holds a ŷ with m(p, ŷ) > u (the u test of
`ModelConfig.similarity`, A = p). Choices the paper leaves open:

- a population is a candidate once, at the first computation where it exceeds F (its
  paratope never changes, and m(p, p) with k = 10 is often below u, so re-offering it
  at every computation would fill Y with copies);
- candidates are offered in the order given: runs in input order, then time, then robot;
- Y_(n+1) holds the order-n detections only; it does not start from Y_n (the paper adds
  the order-n model's detections "to a second order repertoire"; an order-n model that
  still needs a ŷ of Y_n detects with it, so that paratope comes back as a candidate);
- ``order`` of a repertoire is the n of Y_n, the order of the model it feeds
  (Y_1 is built from order-0 runs and feeds ``aapd detect --order 1``);
- leave-one-out (`leave_one_out`) rebuilds Y from the other runs' candidates, so the
  u test sees exactly what it would have seen without run i;
- the ground truth at the detection (d_l, d_r, d_s) and the label
  (`aapd_tools.model.diagnosis`) are stored with each ŷ.

Parquet layout: one row per ŷ with ``channel``, ``order``, ``dim``, ``length``,
``paratope`` (list of dim·length float64, row-major [dim, length]), ``source_run``,
``source_robot``, ``source_t_ns``, ``population_id``, ``x``, ``d_l``, ``d_r``, ``d_s``,
``label``; metadata ``aapd.repertoire`` (JSON: order, channels, dims, model version,
config and encoding hashes, config; ``kind`` "normal" for a normal-behaviour repertoire
Y_N, `aapd_tools.model.normal`, absent for a Y).
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from aapd_tools.atomic import atomic_file
from aapd_tools.errors import ModelError
from aapd_tools.model import kernels
from aapd_tools.model.config import MODEL_VERSION, ModelConfig
from aapd_tools.model.diagnosis import label_from_truth
from aapd_tools.model.paratopes import CHANNEL_COLUMNS
from aapd_tools.model.signed import signed_admits
from aapd_tools.pointers import parquet_error
from aapd_tools.vocab import Reduce, Residual

__all__ = ["KIND_FAULT", "KIND_NORMAL", "Candidate", "Repertoire", "build_repertoire",
           "leave_one_out"]  # fmt: skip

#: `Repertoire.kind`: a learned Y_n of detections (the paper's) or a Y_N of normal behaviour.
KIND_FAULT = "fault"
KIND_NORMAL = "normal"


class Candidate(NamedTuple):
    """A population that exceeded F: a candidate ŷ for the next order's repertoire."""

    run: str
    robot: str
    channel: str
    t_ns: int
    population_id: int
    x: float
    paratope: np.ndarray  # [dim, l], normalised
    d_l: float
    d_r: float
    d_s: float


_PROV = ("source_run", "source_robot", "source_t_ns", "population_id", "x", "d_l", "d_r", "d_s")


@dataclass
class Repertoire:
    """A learned repertoire Y (per channel arrays + labels + provenance).

    Attributes:
        order: n of Y_n (a Y_n feeds an order-n model).
        channels: the channels it was built for (a channel may hold no ŷ).
        dims: per channel, the telemetry columns of the paratope dimensions.
        paratopes: per channel, [n_y, dim, l] normalised paratopes.
        info: per channel, a DataFrame of provenance (source_run, source_robot,
            source_t_ns, population_id, x, d_l, d_r, d_s) and ``label``.
        config_hash, encoding_hash, model_version: of the config that built it.
        config: that config as a dict.
        kind: "fault" (a Y_n, the paper's) or "normal" (a Y_N of healthy paratopes,
            `aapd_tools.model.normal`; order 0).
    """

    order: int
    channels: tuple[str, ...]
    dims: dict[str, tuple[str, ...]]
    paratopes: dict[str, np.ndarray]
    info: dict[str, pd.DataFrame]
    config_hash: str
    encoding_hash: str
    model_version: str = MODEL_VERSION
    config: dict[str, Any] = field(default_factory=dict)
    kind: str = KIND_FAULT

    def size(self, channel: str) -> int:
        """Number of ŷ of ``channel``."""
        return int(self.paratopes[channel].shape[0]) if channel in self.paratopes else 0

    def labels(self, channel: str) -> np.ndarray:
        """Labels of ``channel``'s ŷ (object array)."""
        if channel not in self.info:
            return np.array([], dtype=object)
        return self.info[channel]["label"].to_numpy(dtype=object)

    def provenance(self) -> dict[str, Any]:
        """Small JSON-able summary written into detections metadata."""
        kind = {} if self.kind == KIND_FAULT else {"kind": self.kind}
        return kind | {
            "order": self.order,
            "channels": list(self.channels),
            "dims": {c: list(d) for c, d in self.dims.items()},
            "sizes": {c: self.size(c) for c in self.channels},
            "model_version": self.model_version,
            "config_hash": self.config_hash,
            "encoding_hash": self.encoding_hash,
        }

    def check(
        self, config: ModelConfig, channels: Sequence[str], dims: Mapping[str, Sequence[str]]
    ) -> None:
        """Refuse use with another model version, encoding, channel or dimensions.

        Raises:
            ModelError: with the reason.
        """
        if self.kind != KIND_FAULT:
            msg = (
                "this is a normal-behaviour repertoire Y_N, not a Y_n: name it in the "
                "config's normal_repertoire"
            )
            raise ModelError(msg)
        self.check_encoding(config, channels, dims)

    def check_encoding(
        self, config: ModelConfig, channels: Sequence[str], dims: Mapping[str, Sequence[str]]
    ) -> None:
        """`check` without the kind: model version, encoding, channels and dimensions.

        Raises:
            ModelError: with the reason.
        """
        if self.model_version != MODEL_VERSION:
            msg = (
                f"repertoire is from model version {self.model_version}, "
                f"this is {MODEL_VERSION}; rebuild it with train-repertoire"
            )
            raise ModelError(msg)
        if self.encoding_hash != config.encoding_hash():
            msg = (
                "repertoire was built with another paratope encoding (l or normalisation "
                f"differ: {self.encoding_hash} vs {config.encoding_hash()})"
            )
            raise ModelError(msg)
        for ch in channels:
            if ch not in self.channels:
                have = ", ".join(self.channels) or "none"
                msg = f"repertoire holds {have} paratopes only; it cannot be used for {ch}"
                raise ModelError(msg)
            if tuple(self.dims[ch]) != tuple(dims[ch]):
                msg = (
                    f"repertoire {ch} paratopes have dimensions {tuple(self.dims[ch])} "
                    f"but the input gives {tuple(dims[ch])}"
                )
                raise ModelError(msg)

    def save(self, path: Path | str, *, force: bool = False) -> Path:
        """Write Y as Parquet (module docstring), atomically."""
        rows: dict[str, list[Any]] = {k: [] for k in ("channel", "order", "dim", "length")}
        rows.update({k: [] for k in (*_PROV, "label", "paratope")})
        for ch in self.channels:
            arr = self.paratopes[ch]
            info = self.info[ch]
            for i in range(arr.shape[0]):
                rows["channel"].append(ch)
                rows["order"].append(self.order)
                rows["dim"].append(arr.shape[1])
                rows["length"].append(arr.shape[2])
                rows["paratope"].append(arr[i].ravel().tolist())
                for k in (*_PROV, "label"):
                    rows[k].append(info[k].iloc[i])
        types = {
            "channel": pa.string(),
            "order": pa.int64(),
            "dim": pa.int64(),
            "length": pa.int64(),
            "paratope": pa.list_(pa.float64()),
            "source_run": pa.string(),
            "source_robot": pa.string(),
            "source_t_ns": pa.int64(),
            "population_id": pa.int64(),
            "x": pa.float64(),
            "d_l": pa.float64(),
            "d_r": pa.float64(),
            "d_s": pa.float64(),
            "label": pa.string(),
        }
        cols = ["channel", "order", "dim", "length", "paratope", *_PROV, "label"]
        arrays = []
        for c in cols:
            vals = rows[c]
            if types[c] == pa.float64():
                vals = [float(v) for v in vals]
                arrays.append(
                    pa.array(vals, type=pa.float64(), mask=np.isnan(vals) if vals else None)
                )
            elif types[c] == pa.int64():
                arrays.append(pa.array([int(v) for v in vals], type=pa.int64()))
            else:
                arrays.append(pa.array(vals, type=types[c]))
        table = pa.Table.from_arrays(arrays, names=cols)
        meta = {**self.provenance(), "config": self.config}
        table = table.replace_schema_metadata(
            {b"aapd.repertoire": json.dumps(meta, sort_keys=True).encode()}
        )
        with atomic_file(path, force=force) as tmp:
            pq.write_table(table, tmp, compression="zstd")
        return Path(path)

    @classmethod
    def load(cls, path: Path | str) -> Repertoire:
        """Read a Y written by `save`.

        Raises:
            ModelError: not a readable repertoire file.
        """
        path = Path(path)
        try:
            table = pq.read_table(path)
        except (OSError, pa.ArrowException) as err:
            msg = parquet_error(path, err)
            raise ModelError(msg) from err
        md = table.schema.metadata or {}
        if b"aapd.repertoire" not in md:
            msg = f"{path}: not a repertoire (no aapd.repertoire metadata)"
            raise ModelError(msg)
        try:
            meta = json.loads(md[b"aapd.repertoire"])
            df = table.to_pandas()
            order = int(meta["order"])
            channels = tuple(meta["channels"])
            dims = {c: tuple(d) for c, d in meta["dims"].items()}
            paratopes, info = {}, {}
            for ch in channels:
                sub = df[df["channel"] == ch].reset_index(drop=True)
                n_dim = len(dims[ch])
                length = int(sub["length"].iloc[0]) if len(sub) else 0
                arr = np.array([np.asarray(v, dtype=np.float64) for v in sub["paratope"]])
                paratopes[ch] = arr.reshape(len(sub), n_dim, length)
                part = sub[[*_PROV, "label"]].copy()
                for c in ("d_l", "d_r", "d_s", "x"):
                    part[c] = part[c].to_numpy(dtype=float, na_value=np.nan)
                info[ch] = part
            return cls(
                order=order,
                channels=channels,
                dims=dims,
                paratopes=paratopes,
                info=info,
                config_hash=str(meta["config_hash"]),
                encoding_hash=str(meta["encoding_hash"]),
                model_version=str(meta["model_version"]),
                config=dict(meta.get("config", {})),
                kind=str(meta.get("kind", KIND_FAULT)),
            )
        except (KeyError, ValueError, TypeError) as err:
            msg = f"{path}: malformed repertoire ({err})"
            raise ModelError(msg) from err


def build_repertoire(
    candidates: Iterable[Candidate],
    *,
    order: int,
    config: ModelConfig,
    channels: Sequence[str],
    dims: Mapping[str, Sequence[str]],
    d0: float = 0.75,
    exclude_runs: Iterable[str] = (),
    labeller: Any = None,
) -> Repertoire:
    """Build Y_order from candidates (the detections of order − 1 runs).

    Args:
        candidates: in the order they should be offered (module docstring).
        order: n of the Y_n being built (≥ 1).
        config: the model config (the u test and its parameters).
        channels: channels Y is built for.
        dims: per channel, the paratope dimensions (telemetry columns).
        d0: ground-truth threshold of the labels.
        exclude_runs: runs whose candidates are ignored (leave-one-out).
        labeller: optional ``f(candidate) -> label`` (e.g. from a maintenance log);
            default: `label_from_truth`.

    Returns:
        The repertoire.
    """
    if order < 1:
        msg = f"a learned repertoire has order >= 1, got {order}"
        raise ModelError(msg)
    excluded = set(exclude_runs)
    channels = tuple(str(c) for c in channels)  # plain words (a Channel member is one)
    use_max = config.similarity_reduce == Reduce.max
    accepted: dict[str, list[Candidate]] = {c: [] for c in channels}
    arrays: dict[str, np.ndarray] = {}
    cums: dict[str, np.ndarray] = {}
    counts = dict.fromkeys(channels, 0)
    for cand in candidates:
        ch = cand.channel
        if ch not in accepted or cand.run in excluded:
            continue
        p = np.ascontiguousarray(cand.paratope, dtype=np.float64)
        if ch not in arrays:
            arrays[ch] = np.zeros((16, *p.shape))
            cums[ch] = np.zeros((16, p.shape[0], p.shape[1] + 1))
        cp = kernels.prefix(p)
        n = counts[ch]
        if not _admits(p, cp, arrays[ch], cums[ch], n, config, ch, dims[ch], use_max):
            continue
        if n == arrays[ch].shape[0]:
            arrays[ch] = np.concatenate([arrays[ch], np.zeros_like(arrays[ch])])
            cums[ch] = np.concatenate([cums[ch], np.zeros_like(cums[ch])])
        arrays[ch][n] = p
        cums[ch][n] = cp
        counts[ch] = n + 1
        accepted[ch].append(cand)
    paratopes, info = {}, {}
    for ch in channels:
        n_dim = len(dims[ch])
        paratopes[ch] = (
            arrays[ch][: counts[ch]].copy() if ch in arrays else np.zeros((0, n_dim, config.l))
        )
        acc = accepted[ch]
        lab = labeller or (lambda c: label_from_truth(c.channel, c.d_l, c.d_r, c.d_s, d0=d0))
        info[ch] = pd.DataFrame(
            {
                "source_run": [c.run for c in acc],
                "source_robot": [c.robot for c in acc],
                "source_t_ns": np.array([c.t_ns for c in acc], dtype=np.int64),
                "population_id": np.array([c.population_id for c in acc], dtype=np.int64),
                "x": np.array([c.x for c in acc], dtype=np.float64),
                "d_l": np.array([c.d_l for c in acc], dtype=np.float64),
                "d_r": np.array([c.d_r for c in acc], dtype=np.float64),
                "d_s": np.array([c.d_s for c in acc], dtype=np.float64),
                "label": np.array([lab(c) for c in acc], dtype=object),
            }
        )
    return Repertoire(
        order=order,
        channels=tuple(channels),
        dims={c: tuple(dims[c]) for c in channels},
        paratopes=paratopes,
        info=info,
        config_hash=config.config_hash(),
        encoding_hash=config.encoding_hash(),
        config=config.to_dict(),
    )


def _admits(p, cp, members, cmembers, n, config, channel, dims, use_max) -> bool:
    """The Y admission u test (Eq. (1), A = p) with the config's variants.

    ΔP weighting (`ChannelConfig.weights`) scales both sides as the monitor does, so Y
    keeps the unweighted paratopes; ``y_residual = "signed"`` sums signed differences
    (`aapd_tools.model.signed`). Neither set: the paper's test, `kernels.admit`.
    """
    sim = config.similarity
    full = CHANNEL_COLUMNS.get(channel, tuple(dims))  # a channel file's: its own columns
    w = config.channel(channel).dim_weights(tuple(dims), full)
    if config.y_residual == Residual.signed:
        pw, mw = (p, members[:n]) if w is None else (p * w[:, None], members[:n] * w[:, None])
        return signed_admits(pw, mw, s=sim.s, g=sim.g, k=sim.k, u=config.u, joint=config.joint,
                             use_max=use_max)  # fmt: skip
    if w is not None:
        p = np.ascontiguousarray(p * w[:, None])
        members = np.ascontiguousarray(members[:n] * w[:, None])
        cp, cmembers = kernels.prefix(p), kernels.prefix(members)
    return bool(kernels.admit(p, cp, members, cmembers, n, sim.s, sim.g, sim.k, config.u,
                              config.joint, use_max))  # fmt: skip


def leave_one_out(
    candidates: Sequence[Candidate], runs: Sequence[str], **kwargs: Any
) -> dict[str, Repertoire]:
    """For each run, the repertoire built from every other run's candidates.

    Args:
        candidates: all runs' candidates (as for `build_repertoire`).
        runs: the runs to leave out one at a time.
        **kwargs: passed to `build_repertoire` (order, config, channels, dims, ...).
    """
    return {run: build_repertoire(candidates, exclude_runs=(run,), **kwargs) for run in runs}
