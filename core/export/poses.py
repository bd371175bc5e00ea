"""Torch frames along a taught seam, and its sharp corners.

Tool frame at each point (workpiece frame): z = −n (the torch points into the material),
x = the travel tangent projected onto the surface (t − (t·n)n), y = z × x; then
``R_tool = R_seam · R_y(travel) · R_x(work)``: the travel angle about the tool's y
(push > 0 tips the torch axis forward, along the travel), then the work angle about the
new x (right-hand rule about the travel direction).

The tangent at a point is the mean of the directions of its two segments (at the ends
extrapolated to second order), except at a sharp corner — where the seam turns by more
than ``corner_deg`` within ``corner_window_mm``, or kinks (:func:`find_corners`) — which
gets two frames: the incoming leg's (arrive) and the outgoing leg's (depart), so
the torch holds each leg's heading up to the corner and turns on the spot there. Where
the tangent is parallel to the normal the previous point's x is kept. Rotations by
``scipy.spatial.transform``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from core.export._errors import ExportError


@dataclass(frozen=True)
class TorchFrames:
    """Per path point (N): positions ``p`` N×3 (mm, workpiece frame), the torch rotation
    arriving at the point ``R_in`` and leaving it ``R_out`` (tool into workpiece; equal
    except at corners), ``corner`` N bool."""

    p: NDArray[np.float64]
    R_in: Rotation
    R_out: Rotation
    corner: NDArray[np.bool_]

    def __len__(self) -> int:
        return len(self.p)


def check_path(points: NDArray, normals: NDArray) -> None:
    """ExportError naming the first bad point of a path (N×3 points and unit normals)."""
    if points.ndim != 2 or points.shape[1] != 3 or len(points) < 2:
        raise ExportError(f"points: a path needs at least 2 points (N×3), got {points.shape}")
    if normals.shape != points.shape:
        raise ExportError("normals: must match the points (N×3)")
    bad = ~np.all(np.isfinite(points), axis=1) | ~np.all(np.isfinite(normals), axis=1)
    if bad.any():
        raise ExportError(f"points[{int(np.flatnonzero(bad)[0])}]: not finite (NaN or inf)")
    length = np.linalg.norm(normals, axis=1)
    off = np.abs(length - 1.0) > 1e-3
    if off.any():
        k = int(np.flatnonzero(off)[0])
        raise ExportError(f"points[{k}].n: has length {length[k]:.4g}, must be unit")
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    if steps.sum() < 1e-6:
        raise ExportError("points: the path has no length (all points coincide)")


def _unit(v: NDArray) -> NDArray[np.float64]:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 1e-12)


def _windowed_turn(p: NDArray, s: NDArray, h: float) -> NDArray[np.float64]:
    """Turn (degrees) at each point between the chord from s − h and the chord to s + h."""
    back = np.column_stack([np.interp(s - h, s, p[:, k]) for k in range(3)])
    ahead = np.column_stack([np.interp(s + h, s, p[:, k]) for k in range(3)])
    a, b = _unit(p - back), _unit(ahead - p)
    valid = (np.linalg.norm(p - back, axis=1) > 1e-9) & (np.linalg.norm(ahead - p, axis=1)
                                                        > 1e-9)
    return np.where(valid, np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", a, b),
                                                          -1, 1))), 0.0)


def find_corners(points: NDArray, corner_deg: float = 30.0, window_mm: float = 2.0,
                 kink_deg: float | None = None) -> NDArray[np.bool_]:
    """N bool: the corners of a seam (N×3, mm), one point (the sharpest) per turn.

    A corner is where the seam turns by more than ``corner_deg`` between the chord
    ``window_mm``/2 behind and the chord ``window_mm``/2 ahead — or, with ``kink_deg``, a
    kink: a turn of more than ``kink_deg`` there that is over 3× the turn one window
    before and one window after (a bend concentrated at a point, not a curve: a torch
    that follows it through a blend would be off by half the turn at the kink)."""
    p = np.asarray(points, float)
    n = len(p)
    out = np.zeros(n, bool)
    if n < 3:
        return out
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    h = window_mm / 2.0
    turn = _windowed_turn(p, s, h)
    sharp = turn > corner_deg
    if kink_deg is not None:
        around = np.maximum(np.interp(s - window_mm, s, turn), np.interp(s + window_mm, s,
                                                                          turn))
        ends = (s < window_mm) | (s > s[-1] - window_mm)  # no window on one side
        around = np.where(ends, np.minimum(around, np.interp(s, s, turn) / 3.0), around)
        sharp |= (turn > kink_deg) & (turn > 3.0 * around)
    i = 0
    while i < n:  # one corner per run of sharp points: the sharpest
        if not sharp[i]:
            i += 1
            continue
        j = i
        while j + 1 < n and sharp[j + 1] and s[j + 1] - s[i] <= window_mm:
            j += 1
        out[i + int(np.argmax(turn[i:j + 1]))] = True
        i = j + 1
    return out


def _frames(n: NDArray, t: NDArray) -> NDArray[np.float64]:
    """Seam frames (M×3×3, columns x, y, z) for unit normals n and tangents t (M×3)."""
    x = t - np.einsum("ij,ij->i", t, n)[:, None] * n
    length = np.linalg.norm(x, axis=1)
    degenerate = np.flatnonzero(length < 1e-6)
    start = int(degenerate[0]) if degenerate.size else len(n)
    x_prev = x[start - 1] / length[start - 1] if start > 0 else np.array([1.0, 0.0, 0.0])
    for k in range(start, len(n)):  # tangent ∥ normal: keep the previous x (rare)
        if length[k] < 1e-6:
            x[k] = x_prev - (x_prev @ n[k]) * n[k]
            if np.linalg.norm(x[k]) < 1e-9:
                x[k] = np.array([0.0, 1.0, 0.0]) - n[k][1] * n[k]
            length[k] = np.linalg.norm(x[k])
        x_prev = x[k] / length[k]
    x = x / length[:, None]
    z = -n
    return np.stack([x, np.cross(z, x), z], axis=2)


def torch_frames(points: NDArray, normals: NDArray, *, work_deg: float = 0.0,
                 travel_deg: float = 10.0, corner_deg: float = 30.0,
                 corner_window_mm: float = 2.0, kink_deg: float | None = 1.0
                 ) -> TorchFrames:
    """Torch frames for a path (workpiece frame points and unit normals, N×3, mm);
    corners by :func:`find_corners`."""
    p = np.asarray(points, dtype=np.float64)
    nrm = np.asarray(normals, dtype=np.float64)
    check_path(p, nrm)
    nrm = _unit(nrm)
    corner = find_corners(p, corner_deg, corner_window_mm, kink_deg)
    d = _unit(np.diff(p, axis=0))  # N−1 segment directions (zero for repeated points)
    first, last = d[:1], d[-1:]
    if len(d) > 1:  # the ends: second order (the seam may curve there), unless a corner
        if not corner[1]:
            first = _unit(1.5 * d[:1] - 0.5 * d[1:2])
        if not corner[-2]:
            last = _unit(1.5 * d[-1:] - 0.5 * d[-2:-1])
    before = np.vstack([first, d])  # direction of the segment ending at each point
    after = np.vstack([d, last])  # ... and of the one starting there
    mean = _unit(before + after)
    mean[0], mean[-1] = first[0], last[0]
    t_in = np.where(corner[:, None], before, mean)
    t_out = np.where(corner[:, None], after, mean)
    t_in = np.where(np.linalg.norm(t_in, axis=1, keepdims=True) > 0, t_in, after)
    t_out = np.where(np.linalg.norm(t_out, axis=1, keepdims=True) > 0, t_out, after)
    m_in, m_out = _frames(nrm, t_in), _frames(nrm, t_out)
    tilt = Rotation.from_euler("YX", [travel_deg, work_deg], degrees=True)
    return TorchFrames(p, Rotation.from_matrix(m_in) * tilt,
                       Rotation.from_matrix(m_out) * tilt, corner)
