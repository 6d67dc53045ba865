"""`aapd`: the AAPD model itself behind the detector protocol (unchanged; the default).

``detect`` is `aapd_tools.model.detect.run_detection` at the order of the repertoire
it holds (order 0 without one, so it needs no training); ``fit`` is train-repertoire:
order-0 runs over the training recordings, every population above F offered to Y_1
(labels from the ground truth at d0), so a fitted AAPD detects at order 1.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Self

import pandas as pd

from aapd_tools.errors import ModelError
from aapd_tools.model.config import ModelConfig, ModelWarning
from aapd_tools.model.detect import run_detection
from aapd_tools.model.detectors.base import (
    DEFAULT_CHANNELS,
    TrainingRun,
    check_fraction,
    fingerprint,
)
from aapd_tools.model.repertoire import Repertoire
from aapd_tools.model.training import gather_candidates
from aapd_tools.vocab import Engine, parse

__all__ = ["AapdDetector", "AapdParams"]


@dataclass(frozen=True)
class AapdParams:
    """What the protocol adds to `ModelConfig` (the model's own parameters live there).

    Attributes:
        engine: "numba" (default) or "numpy" (the reference).
        d0: the ground-truth threshold of Y's labels (fit).
    """

    engine: str = Engine.numba.value
    d0: float = 0.75

    def __post_init__(self) -> None:
        object.__setattr__(self, "engine", parse(Engine, self.engine, "engine").value)
        check_fraction("d0", self.d0)


class AapdDetector:
    """The AAPD model (module docstring)."""

    name: ClassVar[str] = "aapd"
    needs_training: ClassVar[bool] = False
    Params: ClassVar[type] = AapdParams

    def __init__(
        self,
        params: AapdParams | None = None,
        config: ModelConfig | None = None,
        repertoire: Repertoire | None = None,
    ) -> None:
        self.params = params or AapdParams()
        self.config = config or ModelConfig()
        self.repertoire_ = repertoire
        self.training_: dict[str, Any] = {}

    @property
    def fitted(self) -> bool:
        """Whether it holds a learned Y (fitted, or given)."""
        return self.repertoire_ is not None

    @property
    def order(self) -> int:
        """The model order: Y's (0 without one)."""
        return self.repertoire_.order if self.repertoire_ is not None else 0

    def describe(self) -> dict[str, Any]:
        """Name, parameters, order and training provenance (JSON-able)."""
        rep = self.repertoire_.provenance() if self.repertoire_ is not None else None
        return {
            "detector": self.name,
            "params": dataclasses.asdict(self.params),
            "order": self.order,
            "repertoire": rep,
            "training": self.training_,
        }

    def fit(self, runs: Sequence[TrainingRun]) -> Self:
        """Y_1 from order-0 runs over the training recordings (train-repertoire).

        Raises:
            ModelError: no training runs, or no channel runs on them.
        """
        runs = [TrainingRun(*r) for r in runs]  # (run, table) pairs too
        if not runs:
            msg = "aapd: fit needs at least one training run"
            raise ModelError(msg)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ModelWarning)
            found = gather_candidates(
                ((r.run, r.table, self.config) for r in runs),
                channels=(*DEFAULT_CHANNELS, *(c.name for c in self.config.channels)),
            )  # a channel file's channels (the config's) too
        self.repertoire_ = found.build(d0=self.params.d0)
        self.training_ = {
            "runs": [r.run for r in runs],
            "fingerprint": fingerprint(runs),
            "channels": list(found.channels),
        }
        return self

    def detect(
        self, table: pd.DataFrame, *, run: str = "run", channels: Sequence[str] = DEFAULT_CHANNELS
    ) -> pd.DataFrame:
        """The AAPD detections timeline (channels Y cannot serve are dropped with a warning)."""
        rep = self.repertoire_
        chans = tuple(channels)
        if rep is not None:
            chans = tuple(c for c in channels if c in rep.channels)
            if not chans:
                msg = f"repertoire holds {', '.join(rep.channels)} paratopes only"
                raise ModelError(msg)
            if len(chans) < len(tuple(channels)):
                missing = sorted(set(channels) - set(chans))
                warnings.warn(
                    f"repertoire has no {', '.join(missing)} channel: running {', '.join(chans)}",
                    ModelWarning,
                    stacklevel=2,
                )
        return run_detection(
            table, self.config, rep, chans, run, engine=self.params.engine
        ).timeline
