"""What both the PDF's and the HTML's figures draw, taken once from the report."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from backend.schemas.inspection import InspectionReport

STATE_COLOURS = {"pass": "#2e9e44", "fail": "#d62f2f", "not measured": "#9a9a9a"}
LABELS = {"gap": "gap width (mm)", "step": "high-low step (mm)",
          "offset": "offset from the reference (mm)"}


@dataclass(frozen=True)
class Profile:
    """One quantity along the seam: ``s_mm`` M, ``value_mm`` M (NaN not measured),
    ``limit_mm`` (None: not limited)."""

    quantity: str
    s_mm: NDArray[np.float64]
    value_mm: NDArray[np.float64]
    limit_mm: float | None


def profiles(report: InspectionReport) -> list[Profile]:
    """Gap and step (and offset when measured), those with any value."""
    pts = report.points
    s = np.asarray(pts.s_mm, float)
    out = []
    for q, col in (("gap", pts.gap_mm), ("step", pts.step_mm), ("offset", pts.offset_mm)):
        v = np.array([np.nan if x is None else x for x in col], float)
        if np.isfinite(v).any():
            out.append(Profile(q, s, v, report.limits_mm.get(q)))
    return out


def top_view(report: InspectionReport) -> dict[str, NDArray[np.float64]]:
    """The seam from above (workpiece x, y in mm), its points by verdict state."""
    p = np.asarray(report.points.p_work, float).reshape(-1, 3)
    state = np.asarray(report.points.state)
    return {k: p[state == k, :2] for k in STATE_COLOURS}
