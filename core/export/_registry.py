"""The list of formats and the one entry point."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from core.export import abb, gcode, kuka, native, urscript
from core.export import csv as csv_format
from core.export._base import ExportError, ExportOptions, ExportResult
from core.path import PathFile, path_from_document


@dataclass(frozen=True)
class Format:
    key: str
    title: str
    write: Callable[[PathFile, ExportOptions], ExportResult]


FORMATS: dict[str, Format] = {f.key: f for f in (
    Format("json", "seamteach-path/1 (native JSON)", native.write),
    Format("csv", "CSV: position, normal, tangent, gap width", csv_format.write),
    Format("abb", "ABB RAPID module (.mod)", abb.write),
    Format("kuka", "KUKA KRL .src + .dat (zip)", kuka.write),
    Format("urscript", "Universal Robots URScript", urscript.write),
    Format("gcode", "G-code, 3-axis gantry", gcode.write_3axis),
    Format("gcode5", "G-code, 5-axis gantry (A/B)", gcode.write_5axis),
)}


def export_path(document: dict[str, Any], fmt: str, options: ExportOptions | None = None
                ) -> ExportResult:
    """Export a path document in format ``fmt`` (a key of :data:`FORMATS`)."""
    if fmt not in FORMATS:
        raise ExportError(f"unknown export format {fmt!r}; one of {', '.join(FORMATS)}")
    path = path_from_document(document)
    if len(path.p) == 0:
        raise ExportError("the path has no points")
    return FORMATS[fmt].write(path, options or ExportOptions())
