"""Fitted detectors on disk, in a format that is safe to load: no unpickling of a user's file.

A model file is a zip archive:

- ``detector.json``: format tag and version, the detector's name, its parameters, the
  model config (normalisation), what it learned that fits in JSON (thresholds,
  dimensions) and its training provenance (run names, input paths, the fingerprint of
  the training tables, `aapd_tools.model.detectors.base.fingerprint`);
- ``arrays.npz``: learned numeric arrays, read with ``allow_pickle=False``;
- ``estimators/<channel>.skops``: scikit-learn estimators (IsolationForest,
  HistGradientBoostingClassifier) in skops' format, loaded only when every type skops
  would not trust by default is on `TRUSTED_TYPES` (the tree classes of those two
  estimators); anything else is refused, not executed;
- ``repertoire.parquet``: AAPD's learned Y (its own Parquet format).
"""

from __future__ import annotations

import io
import json
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from aapd_tools.atomic import atomic_file
from aapd_tools.errors import ModelError
from aapd_tools.model.config import ModelConfig
from aapd_tools.model.detectors import DETECTORS, make_detector
from aapd_tools.model.detectors.aapd import AapdDetector
from aapd_tools.model.repertoire import Repertoire

__all__ = ["FORMAT", "TRUSTED_TYPES", "load_detector", "save_detector"]

FORMAT = "aapd-detector"
VERSION = 1
#: The types of the estimators we store that skops does not trust by default.
TRUSTED_TYPES = frozenset(
    {
        "sklearn.tree._tree.Tree",
        "sklearn.ensemble._hist_gradient_boosting.predictor.TreePredictor",
    }
)


def save_detector(
    det: Any, path: Path | str, *, inputs: list[str] | None = None, force: bool = False
) -> Path:
    """Write a fitted detector (module docstring), atomically.

    Args:
        det: a fitted detector.
        path: the model file.
        inputs: the training inputs' paths, recorded with the provenance.
        force: replace an existing file.

    Raises:
        ModelError: the detector is not fitted.
        OutputError: the file exists (without ``force``) or cannot be written.
    """
    if not det.fitted:
        msg = f"the {det.name} detector is not fitted: nothing to save"
        raise ModelError(msg)
    desc = det.describe()
    meta: dict[str, Any] = {
        "format": FORMAT,
        "version": VERSION,
        "detector": det.name,
        "params": desc["params"],
        "config": det.config.to_dict(),
        "training": {**det.training_, "inputs": list(inputs or [])},
    }
    with atomic_file(path, force=force) as tmp, zipfile.ZipFile(tmp, "w") as zf:
        if isinstance(det, AapdDetector):
            with tempfile.TemporaryDirectory() as d:
                y = Path(d) / "y.parquet"
                det.repertoire_.save(y)  # type: ignore[union-attr]
                zf.write(y, "repertoire.parquet")
        else:
            meta["thresholds"] = {c: _num(t) for c, t in det.thresholds_.items()}
            meta["dims"] = {c: list(d) for c, d in det.dims_.items()}
            buf = io.BytesIO()
            np.savez(buf, **det.state_arrays())
            zf.writestr("arrays.npz", buf.getvalue())
            meta["estimators"] = sorted(det.estimators())
            for name, est in det.estimators().items():
                import skops.io as sio

                zf.writestr(f"estimators/{name}.skops", sio.dumps(est))
        zf.writestr("detector.json", json.dumps(meta, sort_keys=True, indent=1))
    return Path(path)


def _num(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def load_detector(path: Path | str) -> Any:
    """Read a model file written by `save_detector`.

    Raises:
        ModelError: not a model file, a newer format, or an estimator holding types
            outside `TRUSTED_TYPES`.
    """
    path = Path(path)
    try:
        zf = zipfile.ZipFile(path)
    except (OSError, zipfile.BadZipFile) as err:
        msg = f"{path}: not a detector model file ({err})"
        raise ModelError(msg) from err
    with zf:
        try:
            meta = json.loads(zf.read("detector.json"))
        except (KeyError, ValueError) as err:
            msg = f"{path}: not a detector model file (no readable detector.json)"
            raise ModelError(msg) from err
        if not isinstance(meta, dict) or meta.get("format") != FORMAT:
            msg = f"{path}: not a detector model file"
            raise ModelError(msg)
        if int(meta.get("version", 0)) > VERSION:
            msg = f"{path}: model format {meta.get('version')} is newer than this aapd-tools"
            raise ModelError(msg)
        name = meta.get("detector")
        if name not in DETECTORS:
            msg = f"{path}: unknown detector {name!r}"
            raise ModelError(msg)
        config = ModelConfig.from_dict(meta.get("config", {}))
        if name == "crm" and "conv" in meta.get("params", {}):
            msg = (f"{path}: a crm fitted before the CRM followed its authors' affinity and "
                   "stop rule (docs/decisions.md, \"CRM readings\"): fit it again")  # fmt: skip
            raise ModelError(msg)
        det = make_detector(name, meta.get("params", {}), config)
        if isinstance(det, AapdDetector):
            with tempfile.TemporaryDirectory() as d:
                y = Path(d) / "y.parquet"
                y.write_bytes(zf.read("repertoire.parquet"))
                det.repertoire_ = Repertoire.load(y)
        else:
            det.thresholds_ = {
                c: (float(t) if t is not None else float("inf"))
                for c, t in meta.get("thresholds", {}).items()
            }
            det.dims_ = {c: tuple(d) for c, d in meta.get("dims", {}).items()}
            with np.load(io.BytesIO(zf.read("arrays.npz")), allow_pickle=False) as arrays:
                det.load_arrays({k: arrays[k] for k in arrays.files})
            det.load_estimators(
                {
                    e: _load_estimator(path, zf.read(f"estimators/{e}.skops"))
                    for e in meta.get("estimators", [])
                }
            )
        det.training_ = dict(meta.get("training", {}))
    return det


def _load_estimator(path: Path, data: bytes) -> Any:
    import skops.io as sio

    try:
        untrusted = sio.get_untrusted_types(data=data)
    except Exception as err:  # skops raises several types on a damaged archive
        msg = f"{path}: cannot read a stored estimator ({err})"
        raise ModelError(msg) from err
    bad = sorted(set(untrusted) - TRUSTED_TYPES)
    if bad:
        msg = f"{path}: refusing to load an estimator holding untrusted types: {', '.join(bad)}"
        raise ModelError(msg)
    return sio.loads(data, trusted=list(untrusted))
