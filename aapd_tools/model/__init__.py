"""The AAPD model: paratopes, matching specificity, population dynamics, repertoires,
training, diagnosis and metrics. Knows nothing of bags or the simulator: it reads
telemetry tables.

Re-exported here is what a user of the model builds on: its parameters, the detector
(`AapdDetector`, or any detector by name with `make_detector`), repertoires and their
training, and diagnosis labels. The machinery (matching offsets, the monitor's records,
channel plans) stays importable from its own module (`aapd_tools.model.matching`,
`aapd_tools.model.monitor`, `aapd_tools.model.detect`, ...).
"""

from aapd_tools.model.config import (
    MODEL_VERSION,
    ChannelConfig,
    MatchParams,
    ModelConfig,
    ModelWarning,
)
from aapd_tools.model.detectors import AapdDetector, make_detector
from aapd_tools.model.diagnosis import (
    label_from_log,
    label_from_truth,
    log_labeller,
    read_maintenance_log,
)
from aapd_tools.model.repertoire import Repertoire
from aapd_tools.model.training import TrainingSet, gather_candidates, train_repertoire

__all__ = [
    "MODEL_VERSION",
    "AapdDetector",
    "ChannelConfig",
    "MatchParams",
    "ModelConfig",
    "ModelWarning",
    "Repertoire",
    "TrainingSet",
    "gather_candidates",
    "label_from_log",
    "label_from_truth",
    "log_labeller",
    "make_detector",
    "read_maintenance_log",
    "train_repertoire",
]
