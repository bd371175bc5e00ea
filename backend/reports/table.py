"""The inspection report as CSV, one row per point, for MES: each row carries the
traceability fields (a row stands on its own when split), the verdict of its point, the
measured values and the probability of exceeding each limit. A text cell that a
spreadsheet would run as a formula is quoted (core.formats.csvcells, as every CSV the
project writes)."""

from __future__ import annotations

import csv
import io

from backend.schemas.inspection import InspectionReport
from core.formats.csvcells import csv_cell

QUANTITY_COLUMNS = ("gap", "step", "offset")


def _num(x: float | None) -> str:
    return "" if x is None else repr(float(x))


def csv_report(report: InspectionReport) -> bytes:
    t = report.traceability
    fixed = {"part": t.path_name, "seam": t.seam, "path_id": "" if t.path_id is None
             else str(t.path_id), "inspected": t.inspected.isoformat(),
             "seamteach_version": t.seamteach_version,
             "calibration_version": t.calibration_version, "spec": report.spec.name,
             "spec_version": "" if t.spec_version is None else str(t.spec_version),
             "operator": t.operator, "seam_verdict": report.verdict}
    limits = {f"limit_{q}_mm": _num(report.limits_mm.get(q)) for q in QUANTITY_COLUMNS}
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    header = [*fixed, *limits, "index", "s_mm", "x_mm", "y_mm", "z_mm", "state",
              "confidence", "gap_mm", "step_mm", "offset_mm",
              *(f"p_exceed_{q}" for q in QUANTITY_COLUMNS)]
    w.writerow(header)
    pts = report.points
    text = [csv_cell(v) for v in fixed.values()]
    for i, s in enumerate(pts.s_mm):
        x, y, z = pts.p_work[i]
        w.writerow([*text, *limits.values(), i, repr(s), repr(x), repr(y), repr(z),
                    pts.state[i], repr(pts.confidence[i]), _num(pts.gap_mm[i]),
                    _num(pts.step_mm[i]), _num(pts.offset_mm[i]),
                    *(_num(pts.p_exceed[q][i]) if q in pts.p_exceed else ""
                      for q in QUANTITY_COLUMNS)])
    return buf.getvalue().encode()
