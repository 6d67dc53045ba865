"""Detections into the recording: ``aapd detect --annotate OUT.mcap`` for Foxglove.

`annotate` writes the input's messages (MCAP inputs copied as is) plus one
``/<robot>/aapd/detection`` topic per robot (``aapd_msgs/msg/Detection``).
"""

from aapd_tools.annotate.mcap_copy import Additions, CopySummary, NewChannel, copy_mcap
from aapd_tools.annotate.messages import DetectionBlock, detection_blocks, detection_schema
from aapd_tools.annotate.write import (
    ANNOTATE_RECORD,
    AnnotateResult,
    annotate,
    annotate_detections,
    mcap_sources,
)

__all__ = [
    "ANNOTATE_RECORD",
    "Additions",
    "AnnotateResult",
    "CopySummary",
    "DetectionBlock",
    "NewChannel",
    "annotate",
    "annotate_detections",
    "copy_mcap",
    "detection_blocks",
    "detection_schema",
    "mcap_sources",
]
