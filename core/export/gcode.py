"""G-code for a gantry: 3-axis (``G21 G90``, ``G1 X Y Z F`` in mm/min) and 5-axis with A
(about X) and B (about Y) rotary words, the tool axis v = R_x(A)·R_y(B)·(0, 0, −1),
unwrapped along the path. Positions of the tool tip in the machine frame
(``T_base_workpiece``)."""

from __future__ import annotations

import numpy as np

from core.export._base import ExportOptions, ExportResult, safe_name
from core.export.poses import poses_for
from core.path import PathFile


def tool_angles(v: np.ndarray) -> np.ndarray:
    """(A, B) in degrees (N×2) of tool directions v (N×3 unit, into the material)."""
    b = np.degrees(np.arcsin(np.clip(-v[:, 0], -1.0, 1.0)))
    a = np.degrees(np.arctan2(v[:, 1], -v[:, 2]))
    return np.column_stack([a, b])


def _write(path: PathFile, o: ExportOptions, five_axis: bool) -> ExportResult:
    poses = poses_for(path.p, path.n, o)
    T = o.T_base_workpiece
    p = poses.p @ T[:3, :3].T + T[:3, 3]
    v = poses.R.as_matrix()[:, :, 2] @ T[:3, :3].T  # tool z in the machine frame
    ab = np.degrees(np.unwrap(np.radians(tool_angles(v)), axis=0))
    name = safe_name(o.name, 40)
    f = o.speed_mm_s * 60.0
    lines = [f"( {name}: seamteach, {len(p)} points, {'5' if five_axis else '3'}-axis )",
             "G21 G90 G17"]

    def words(k: int, dz: float = 0.0) -> str:
        s = f"X{p[k, 0]:.4f} Y{p[k, 1]:.4f} Z{p[k, 2] + dz:.4f}"
        return s + (f" A{ab[k, 0]:.4f} B{ab[k, 1]:.4f}" if five_axis else "")

    if o.approach_mm > 0:
        lines.append(f"G0 {words(0, o.approach_mm)}")
    lines.append(f"G1 {words(0)} F{f:.1f}")
    lines += [f"G1 {words(k)}" for k in range(1, len(p))]
    if o.approach_mm > 0:
        lines.append(f"G0 {words(len(p) - 1, o.approach_mm)}")
    lines += ["M30", ""]
    ext = "5axis.nc" if five_axis else "nc"
    return ExportResult(f"{name}.{ext}", "text/plain", "\n".join(lines).encode())


def write_3axis(path: PathFile, options: ExportOptions) -> ExportResult:
    return _write(path, options, False)


def write_5axis(path: PathFile, options: ExportOptions) -> ExportResult:
    return _write(path, options, True)
