"""Torch poses along a taught seam.

Tool frame at each point (workpiece frame): z = −n (the torch points into the material),
x = the travel tangent projected onto the surface (t − (t·n)n), y = z × x. Then the work
angle (about tool x, the seam) and the travel angle (about tool y; push > 0 tips the tool
z forward along the travel, drag < 0). Where tangent and normal are nearly parallel the
previous point's x (or the workpiece x axis) is used. Orientations are made continuous:
neighbouring quaternions never flip sign. Rotations by ``scipy.spatial.transform``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from core.export._base import ExportError, ExportOptions


@dataclass(frozen=True)
class TorchOptions:
    """``work_deg`` about the seam, ``travel_deg`` push (> 0) / drag (< 0);
    ``T_base_workpiece`` (4×4, mm) places the workpiece in the robot's base/user frame;
    ``chord_tolerance_mm`` decimates points that a straight move reproduces within it (0:
    keep all); ``approach_mm`` along the tool axis before the first and after the last
    point."""

    work_deg: float = 0.0
    travel_deg: float = 10.0
    T_base_workpiece: NDArray[np.float64] = field(default_factory=lambda: np.eye(4))
    chord_tolerance_mm: float = 0.05
    approach_mm: float = 20.0


@dataclass(frozen=True)
class Poses:
    """Torch poses in the base frame: positions ``p`` N×3 (mm), rotations ``R`` (scipy,
    N, tool into base) with continuous quaternions ``quat_wxyz`` N×4, and ``index`` N into
    the path's points (after decimation)."""

    p: NDArray[np.float64]
    R: Rotation
    quat_wxyz: NDArray[np.float64]
    index: NDArray[np.intp]

    def __len__(self) -> int:
        return len(self.p)


def _check(points: NDArray, normals: NDArray) -> None:
    if points.ndim != 2 or points.shape[1] != 3 or len(points) < 2:
        raise ExportError(f"a path needs at least 2 points (N×3), got {points.shape}")
    if normals.shape != points.shape:
        raise ExportError("normals must match the points (N×3)")
    bad = ~np.all(np.isfinite(points), axis=1) | ~np.all(np.isfinite(normals), axis=1)
    if bad.any():
        raise ExportError(f"point {int(np.flatnonzero(bad)[0])} is not finite (NaN or inf)")
    length = np.linalg.norm(normals, axis=1)
    off = np.abs(length - 1.0) > 1e-3
    if off.any():
        k = int(np.flatnonzero(off)[0])
        raise ExportError(f"normal {k} has length {length[k]:.4g}, must be unit")


def decimate(points: NDArray, tolerance: float) -> NDArray[np.intp]:
    """Indices of the points to keep so that straight moves between them stay within
    ``tolerance`` mm of every dropped point (greedy, first and last kept)."""
    n = len(points)
    if tolerance <= 0 or n <= 2:
        return np.arange(n)
    keep = [0]
    start = 0
    for j in range(2, n):
        a, b = points[start], points[j]
        ab = b - a
        L = np.linalg.norm(ab)
        mid = points[start + 1:j]
        if L > 0:
            t = np.clip((mid - a) @ ab / L**2, 0, 1)
            d = np.linalg.norm(mid - (a + t[:, None] * ab), axis=1)
        else:
            d = np.linalg.norm(mid - a, axis=1)
        if d.max() > tolerance:
            keep.append(j - 1)
            start = j - 1
    keep.append(n - 1)
    return np.array(keep, dtype=np.intp)


def torch_poses(points: NDArray, normals: NDArray, options: TorchOptions | None = None
                ) -> Poses:
    """Torch poses for a path (workpiece frame points and unit normals, N×3)."""
    o = options or TorchOptions()
    points = np.asarray(points, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64)
    _check(points, normals)
    keep = decimate(points, o.chord_tolerance_mm)
    tangent = np.gradient(points, axis=0)
    mats = []
    x_prev = np.array([1.0, 0.0, 0.0])
    for k in keep:
        n = normals[k] / np.linalg.norm(normals[k])
        t = tangent[k] - (tangent[k] @ n) * n
        if np.linalg.norm(t) < 1e-6 * max(np.linalg.norm(tangent[k]), 1e-12):
            t = x_prev - (x_prev @ n) * n  # tangent ∥ normal: keep the previous x
            if np.linalg.norm(t) < 1e-9:
                t = np.array([0.0, 1.0, 0.0]) - n[1] * n
        x = t / np.linalg.norm(t)
        z = -n
        y = np.cross(z, x)
        mats.append(np.column_stack([x, y, z]))
        x_prev = x
    R_path = Rotation.from_matrix(np.array(mats))
    tilt = Rotation.from_euler("xy", [o.work_deg, o.travel_deg], degrees=True)
    T = np.asarray(o.T_base_workpiece, dtype=np.float64)
    if T.shape != (4, 4):
        raise ExportError("T_base_workpiece must be 4×4")
    R_base = Rotation.from_matrix(T[:3, :3])
    R = R_base * R_path * tilt
    p = points[keep] @ T[:3, :3].T + T[:3, 3]
    q = R.as_quat(scalar_first=True)
    for i in range(1, len(q)):  # continuity: no sign flips between neighbours
        if q[i] @ q[i - 1] < 0:
            q[i] = -q[i]
    return Poses(p, R, q, keep)


def poses_for(points: NDArray, normals: NDArray, options: ExportOptions) -> Poses:
    """Torch poses in the workpiece frame with an export's angles and decimation (each
    format writes the user frame ``T_base_workpiece`` its own way)."""
    return torch_poses(points, normals, TorchOptions(
        work_deg=options.work_deg, travel_deg=options.travel_deg,
        chord_tolerance_mm=options.chord_tolerance_mm))
