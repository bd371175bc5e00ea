"""The export interface: options, results, file naming."""

from __future__ import annotations

import re
from dataclasses import dataclass


class ExportError(ValueError):
    """The path or the options cannot be exported (the message says why)."""


@dataclass(frozen=True)
class ExportOptions:
    """``name``: program name (sanitized per format); ``speed_mm_s``: weld speed."""

    name: str = "seam"
    speed_mm_s: float = 10.0

    def __post_init__(self) -> None:
        if not self.speed_mm_s > 0:
            raise ExportError(f"speed_mm_s must be positive, got {self.speed_mm_s}")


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
