"""The export interface: options, results, file naming."""

from __future__ import annotations

import re
import unicodedata
from dataclasses import dataclass
from datetime import datetime
from typing import Any

import numpy as np
from numpy.typing import NDArray

from core.bounds import Bounds, bounded, check_bounds, param
from core.export._errors import ExportError
from core.export.cell import CellSetup
from core.export.configuration import ProgramConfigurations

__all__ = ["Bounds", "ExportError", "ExportOptions", "ExportResult", "comment_text", "safe_name"]


@dataclass(frozen=True)
class ExportOptions:
    """One export's choices (:func:`core.export.export_path`). Each field: default, unit,
    range and what it does, in its declaration."""

    name: str = param("seam", doc="the program's name (made safe per format)")
    speed_mm_s: float = bounded(10.0, 0.0, 10000.0, lo_open=True, unit="mm/s",
                                doc="the weld speed")
    work_deg: float = bounded(0.0, -60.0, 60.0, unit="deg", doc="the torch's work angle "
                              "(toward a plate, about the seam)")
    travel_deg: float = bounded(10.0, -60.0, 60.0, unit="deg", doc="the torch's travel "
                                "angle (push > 0)")
    approach_mm: float = bounded(20.0, 0.0, 1000.0, unit="mm", doc="approach and retract "
                                 "along the tool axis")
    chord_tolerance_mm: float = bounded(0.05, 0.0, 10.0, unit="mm", doc="how far the "
                                        "controller's motion between the kept targets may "
                                        "leave the taught seam (0: every point kept)")
    orientation_tolerance_deg: float = bounded(0.5, 0.01, 10.0, unit="deg", doc="… and "
                                               "how far its orientation may turn from it")
    weld: bool = param(False, doc="switch the arc on (False: a dry run)")
    cell: CellSetup = param(default_factory=CellSetup, doc="the tool, work object, home and "
                            "controller settings (the cell setup, docs/formats.md)")
    cell_version: int | None = param(None, doc="the stored cell setup's version, written "
                                     "into the header")
    calibration: str | None = param(None, doc="the calibration the path was taught with, "
                                    "as the header names it (its version and fingerprint; "
                                    "None: not known)")
    timestamp: datetime | None = param(None, doc="written into headers that carry a date "
                                       "(None: now)")
    configurations: ProgramConfigurations | None = param(
        None, doc="the arm configuration of each target from the program check (ABB, KUKA, "
        "FANUC and URScript write it so that the robot takes the checked branch; None: "
        "the controller picks one)")

    def __post_init__(self) -> None:
        if not isinstance(self.cell, CellSetup):
            raise ExportError("cell: must be a CellSetup")
        check_bounds(self, error=ExportError)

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
