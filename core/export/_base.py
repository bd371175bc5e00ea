"""The export interface: options, results, file naming."""

from __future__ import annotations

import re
import unicodedata
from dataclasses import dataclass, field
from datetime import datetime
from typing import Any

import numpy as np
from numpy.typing import NDArray

from core.export._errors import ExportError
from core.export.cell import CellSetup

__all__ = ["ExportError", "ExportOptions", "ExportResult", "comment_text", "safe_name"]


@dataclass(frozen=True)
class ExportOptions:
    """``name``: program name (sanitized per format); ``speed_mm_s``: weld speed;
    ``work_deg`` / ``travel_deg``: torch angles (push > 0); ``approach_mm``: approach and
    retract along the tool axis; ``chord_tolerance_mm`` / ``orientation_tolerance_deg``:
    how far the controller's motion between the kept targets may leave the taught seam
    (0 mm: every point kept); ``weld``: switch the arc on (False: a dry run); ``cell``:
    the tool, work object, home and controller settings (:class:`core.export.cell.
    CellSetup`); ``cell_version``: written into the header (the stored setup's version)."""

    name: str = "seam"
    speed_mm_s: float = 10.0
    work_deg: float = 0.0
    travel_deg: float = 10.0
    approach_mm: float = 20.0
    chord_tolerance_mm: float = 0.05
    orientation_tolerance_deg: float = 0.5
    weld: bool = False
    cell: CellSetup = field(default_factory=CellSetup)
    cell_version: int | None = None
    timestamp: datetime | None = None  # written into headers that carry a date (now)

    def __post_init__(self) -> None:
        if not isinstance(self.cell, CellSetup):
            raise ExportError("cell: must be a CellSetup")
        if not (np.isfinite(self.speed_mm_s) and 0 < self.speed_mm_s <= 10000):
            raise ExportError(f"speed_mm_s: must be within (0, 10000], got {self.speed_mm_s}")
        for key in ("work_deg", "travel_deg"):
            v = getattr(self, key)
            if not (np.isfinite(v) and -60.0 <= v <= 60.0):
                raise ExportError(f"{key}: must be within ±60°")
        if not (np.isfinite(self.approach_mm) and 0 <= self.approach_mm <= 1000):
            raise ExportError("approach_mm: must be within 0..1000")
        if not (np.isfinite(self.chord_tolerance_mm) and 0 <= self.chord_tolerance_mm <= 10):
            raise ExportError("chord_tolerance_mm: must be within 0..10")
        if not (np.isfinite(self.orientation_tolerance_deg)
                and 0.01 <= self.orientation_tolerance_deg <= 10):
            raise ExportError("orientation_tolerance_deg: must be within 0.01..10")

    @property
    def T_base_workpiece(self) -> NDArray[np.float64]:
        return self.cell.work_object.T_base_workpiece

    @property
    def T_flange_tcp(self) -> NDArray[np.float64]:
        return self.cell.tool.T_flange_tcp


@dataclass(frozen=True)
class ExportResult:
    filename: str
    media_type: str
    content: bytes
    notes: tuple[str, ...] = ()
    #: the motion written (None for formats without motion: json, csv)
    plan: Any = None


#: characters a comment never carries, per controller, besides line breaks and control
#: characters, and what is written instead: G-code's comment ends at ")" (and may not
#: nest "("), a FANUC TP statement at ";"
COMMENT_FORBIDDEN: dict[str, dict[str, str]] = {
    "gcode": {"(": "[", ")": "]"}, "gcode5": {"(": "[", ")": "]"}, "fanuc": {";": ","}}


def comment_text(text: str, fmt: str = "") -> str:
    """``text`` made safe to write inside one comment line of format ``fmt``: every line
    break and control or format character (``\n``, ``\r``, ``\v``, ``\f``, NEL,
    U+2028/2029, bidi controls…) becomes a space, a character outside printable ASCII
    becomes ``?`` (controllers read their programs as ASCII or a national code page), and
    the format's :data:`COMMENT_FORBIDDEN` characters are replaced: whatever it says, it
    ends where the comment ends and commands nothing."""
    forbidden = COMMENT_FORBIDDEN.get(fmt, {})
    out = []
    for ch in text:
        if ch in forbidden:
            out.append(forbidden[ch])
        elif unicodedata.category(ch)[0] in ("C", "Z") and ch != " ":
            out.append(" ")
        elif not " " <= ch <= "~":
            out.append("?")
        else:
            out.append(ch)
    return "".join(out)


def safe_name(name: str, max_len: int = 64, upper: bool = False, default: str = "seam") -> str:
    """A file/program name of letters, digits and underscores, starting with a letter."""
    s = re.sub(r"[^A-Za-z0-9_]+", "_", name).strip("_")
    if not s or not s[0].isalpha():
        s = (default + "_" + s).strip("_")
    s = s[:max_len].rstrip("_") or default
    return s.upper() if upper else s
