"""CSV: one row per path point (workpiece frame, mm)."""

from __future__ import annotations

import io

import numpy as np

from core.export._base import ExportOptions, ExportResult, safe_name
from core.formats.pathfile import PathFile

HEADER = ["x", "y", "z", "nx", "ny", "nz", "tx", "ty", "tz", "width_mm", "t", "frame"]


def write(path: PathFile, options: ExportOptions) -> ExportResult:
    pts = path.document.get("points", [])
    out = io.StringIO()
    out.write(",".join(HEADER) + "\n")
    for i, e in enumerate(pts):
        tangent = e.get("tangent") or [float("nan")] * 3
        width = e.get("width_mm")
        row = [*path.p[i], *path.n[i], *tangent,
               float("nan") if width is None else width, path.t[i]]
        out.write(",".join("" if not np.isfinite(v) else f"{v:.6f}" for v in row))
        out.write(f",{int(path.frame[i])}\n")
    return ExportResult(f"{safe_name(options.name)}.csv", "text/csv", out.getvalue().encode())
