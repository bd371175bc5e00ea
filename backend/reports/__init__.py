"""The inspection report as files: PDF for the audit (reportlab, figures by matplotlib),
one offline HTML file for engineers (plotly's script inlined, no network), CSV per point
for MES. Each carries the traceability fields and the disclaimer."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from backend.schemas.inspection import InspectionReport, SpcReport

ReportFormat = Literal["pdf", "html", "csv", "json"]
MEDIA = {"pdf": "application/pdf", "html": "text/html; charset=utf-8",
         "csv": "text/csv; charset=utf-8", "json": "application/json"}


@dataclass(frozen=True)
class ReportFile:
    content: bytes
    media_type: str
    filename: str


def render(report: InspectionReport, fmt: ReportFormat, spc: SpcReport | None = None
           ) -> ReportFile:
    """``report`` as a ``fmt`` file (``spc``: the seam's charts, in the HTML report)."""
    stem = safe_stem(report.traceability.path_name or "seam")
    if fmt == "pdf":
        from backend.reports.pdf import pdf_report
        content = pdf_report(report)
    elif fmt == "html":
        from backend.reports.html import html_report
        content = html_report(report, spc)
    elif fmt == "csv":
        from backend.reports.table import csv_report
        content = csv_report(report)
    else:
        content = report.model_dump_json(indent=1).encode()
    return ReportFile(content, MEDIA[fmt], f"{stem}-inspection.{fmt}")


def safe_stem(name: str) -> str:
    """A file name stem from a path name: letters, digits, '-', '_' and '.' kept."""
    out = "".join(c if c.isalnum() or c in "-_." else "_" for c in name)[:80].strip("._")
    return out or "seam"
