"""Reports from detections: metrics per scenario and order, tables, figures, metrics.json."""

from aapd_tools.report.build import (
    MAX_TIMELINES,
    ReportResult,
    render_markdown,
    summary_json,
    write_report,
)
from aapd_tools.report.collect import Group, ReportData, collect, metrics_document
from aapd_tools.report.inputs import DetectionsInput, load_detections, scenario_info
from aapd_tools.report.synthetic import synthetic_timeline

__all__ = [
    "MAX_TIMELINES",
    "DetectionsInput",
    "Group",
    "ReportData",
    "ReportResult",
    "collect",
    "load_detections",
    "metrics_document",
    "render_markdown",
    "scenario_info",
    "summary_json",
    "synthetic_timeline",
    "write_report",
]
