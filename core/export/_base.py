"""The export interface: options, results, file naming."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from datetime import datetime

import numpy as np
from numpy.typing import NDArray


class ExportError(ValueError):
    """The path or the options cannot be exported (the message says why)."""


@dataclass(frozen=True)
class ExportOptions:
    """``name``: program name (sanitized per format); ``speed_mm_s``: weld speed;
    ``work_deg`` / ``travel_deg``: torch angles (push > 0); ``T_base_workpiece``: the
    workpiece (user / work-object) frame in the robot base, 4×4 mm; ``T_flange_tcp``: the
    torch TCP on the flange; ``approach_mm``: approach/retract along the tool axis;
    ``chord_tolerance_mm``: point decimation (0: every point)."""

    name: str = "seam"
    speed_mm_s: float = 10.0
    work_deg: float = 0.0
    travel_deg: float = 10.0
    T_base_workpiece: NDArray[np.float64] = field(default_factory=lambda: np.eye(4))
    T_flange_tcp: NDArray[np.float64] = field(
        default_factory=lambda: np.array([[1.0, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 300.0],
                                          [0, 0, 0, 1]]))
    approach_mm: float = 20.0
    chord_tolerance_mm: float = 0.05
    timestamp: datetime | None = None  # written into headers that carry a date (now)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.speed_mm_s) and self.speed_mm_s > 0):
            raise ExportError(f"speed_mm_s must be positive, got {self.speed_mm_s}")
        for key in ("T_base_workpiece", "T_flange_tcp"):
            T = np.asarray(getattr(self, key), dtype=np.float64)
            if T.shape != (4, 4) or not np.all(np.isfinite(T)) or not np.allclose(
                    T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-6):
                raise ExportError(f"{key} must be a rigid 4×4 transform")
            object.__setattr__(self, key, T)
        for key in ("work_deg", "travel_deg"):
            if not -60.0 <= getattr(self, key) <= 60.0:
                raise ExportError(f"{key} must be within ±60°")
        if self.approach_mm < 0 or self.chord_tolerance_mm < 0:
            raise ExportError("approach_mm and chord_tolerance_mm must be ≥ 0")


@dataclass(frozen=True)
class ExportResult:
    filename: str
    media_type: str
    content: bytes
    notes: tuple[str, ...] = ()


def safe_name(name: str, max_len: int = 64, upper: bool = False, default: str = "seam") -> str:
    """A file/program name of letters, digits and underscores, starting with a letter."""
    s = re.sub(r"[^A-Za-z0-9_]+", "_", name).strip("_")
    if not s or not s[0].isalpha():
        s = (default + "_" + s).strip("_")
    s = s[:max_len].rstrip("_") or default
    return s.upper() if upper else s
