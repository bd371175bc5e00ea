"""Path documents with known gap and step profiles (built here, analytically), for the
inspection tests: a straight seam along workpiece y, one point per ``spacing`` mm."""

from __future__ import annotations

import numpy as np

LENGTH_MM = 100.0


def closing_gap(s: np.ndarray) -> np.ndarray:
    """Gap width (mm): 0.02 mm, opening linearly to 0.08 mm between 40 and 70 mm, then
    0.08 mm."""
    return 0.02 + 0.06 * np.clip((s - 40.0) / 30.0, 0.0, 1.0)


def step_profile(s: np.ndarray) -> np.ndarray:
    """High-low step (mm): 0 outside 20–35 mm, 0.4 mm inside."""
    return np.where((s >= 20.0) & (s <= 35.0), 0.4, 0.0)


def seam_document(*, spacing: float = 0.5, bridged: tuple[float, float] | None = (80.0, 84.0),
                  gap_offset_mm: float = 0.0, calibration_version: str = "cal-7",
                  source: str = "simulated:flat") -> dict:
    """A ``seamteach-path/1`` document with those profiles; ``bridged``: an along-seam
    stretch whose points are bridged (confidence 0, no width)."""
    s = np.arange(0.0, LENGTH_MM + 1e-9, spacing)
    gap = closing_gap(s) + gap_offset_mm
    step = step_profile(s)
    points = []
    for i, si in enumerate(s):
        inside = bridged is not None and bridged[0] <= si <= bridged[1]
        points.append({"p": [0.0, float(si), 0.0], "n": [0.0, 0.0, 1.0], "t": i / 30.0,
                       "frame": i, "tangent": [0.0, 1.0, 0.0],
                       "width_mm": None if inside else round(float(gap[i]), 6),
                       "confidence": 0.0 if inside else 0.95,
                       "step_mm": round(float(step[i]), 6)})
    return {"format": "seamteach-path/1", "units": "mm", "frame": "workpiece",
            "source": source, "calibration": {"format": "seamteach-calibration/1",
                                              "version": calibration_version},
            "points": points, "detections": []}
