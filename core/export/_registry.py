"""The list of formats and the one entry point."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

from core.export import abb, fanuc, gcode, kuka, native, urscript, yaskawa
from core.export import csv as csv_format
from core.export._base import ExportError, ExportOptions, ExportResult
from core.export.motion import CANCEL
from core.formats.pathfile import PathFile, path_from_document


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
    Format("fanuc", "FANUC TP source (.ls)", fanuc.write),
    Format("yaskawa", "Yaskawa INFORM job (.JBI)", yaskawa.write),
    Format("urscript", "Universal Robots URScript", urscript.write),
    Format("gcode", "G-code, 3-axis gantry", gcode.write_3axis),
    Format("gcode5", "G-code, 5-axis gantry (A/B)", gcode.write_5axis),
)}


def export_path(document: dict[str, Any], fmt: str, options: ExportOptions | None = None,
                cancel: Callable[[], bool] | None = None) -> ExportResult:
    """Export a path document as a program or file.

    Parameters
    ----------
    document : dict
        A path document (``seamteach-path/1``, docs/formats.md; workpiece frame, mm).
    fmt : str
        A key of :data:`FORMATS`.
    options : ExportOptions, optional
        The export's choices and the cell setup (default: ExportOptions()).
    cancel : callable, optional
        Asked now and then while planning (True: stop with
        :class:`core.export.motion.ExportCancelled`).

    Returns
    -------
    ExportResult
        The file's name, media type and bytes, notes, and the motion written (None for
        formats without motion).
    """
    token = CANCEL.set(cancel)
    try:
        return _export(document, fmt, options)
    finally:
        CANCEL.reset(token)


def _export(document: dict[str, Any], fmt: str, options: ExportOptions | None
            ) -> ExportResult:
    if fmt not in FORMATS:
        raise ExportError(f"unknown export format {fmt!r}; one of {', '.join(FORMATS)}")
    path = path_from_document(document)
    if len(path.p) == 0:
        raise ExportError("points: the path has no points")
    o = options or ExportOptions()
    result = FORMATS[fmt].write(path, o)
    stem = result.filename.split(".", 1)[0]
    if stem.lower() != o.name.lower():
        result = replace(result, notes=(*result.notes, f"program name {o.name!r} written as "
                                        f"{stem!r} (the controller's naming rules)"))
    return result
