"""Export of taught paths (``seamteach-path/1`` documents) into files for robots,
gantries and spreadsheets. One module per format, one interface: a function from the
validated path and the options to an :class:`ExportResult`; :data:`FORMATS` lists them.
"""

from __future__ import annotations

from core.export._base import Bounds, ExportError, ExportOptions, ExportResult, safe_name
from core.export._registry import FORMATS, export_path
from core.export.cell import CellSetup, Tool, WeldEquipment, WorkObject
from core.export.motion import MotionPlan

__all__ = ["FORMATS", "Bounds", "CellSetup", "ExportError", "ExportOptions", "ExportResult",
           "MotionPlan", "Tool", "WeldEquipment", "WorkObject", "export_path", "safe_name"]
