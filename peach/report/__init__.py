"""``peach-report``: tables and plots from any set of training runs (``metrics.json``)."""

from peach.report.build import Report, build_report, parse_fem_seconds
from peach.report.collect import ReportInputError, collect, find_metrics_files
from peach.report.groups import pareto_front
from peach.report.style import method_color

__all__ = [
    "Report",
    "ReportInputError",
    "build_report",
    "collect",
    "find_metrics_files",
    "method_color",
    "pareto_front",
    "parse_fem_seconds",
]
