"""Seam tracking: the paper's PI controller on the x axis, with feed-forward.

Error e (mm): where the seam crosses the image centre column, its offset on the surface
from the point the image centre row looks at, along the world x axis (the stage axis
across the travel). Output: the x-axis speed (mm/min, the stage's unit in the paper):

    v_x = v_ff − (Kp·e + Ki·Σe)

``Kp`` in (mm/min)/mm and ``Ki`` in (mm/min)/(mm·update), one update per LED frame;
the paper's Kp = 100, Ki = 0.01. ``v_ff`` is the feed-forward of the seam's direction:
a seam running at dx/dy in the workpiece moves across the camera at (dx/dy)·v_y, which
the x axis must match; with it the PI part only removes the residual offset (the
paper's pure PI lags by v_lateral/Kp, ~7 mm on the S-curve). Anti-windup: the integral
only accumulates while the output is not saturated and is clamped to ``integral_limit``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from core.bounds import bounded, check_bounds, param


@dataclass(frozen=True)
class TrackingParams:
    """Settings of the PI tracker (:class:`PIController`). Each field: default, unit,
    range and what it does, in its declaration."""

    kp: float = bounded(100.0, 0.0, 10000.0, unit="(mm/min)/mm", doc="proportional gain: "
                        "cross-axis speed per mm of tracking error")
    ki: float = bounded(0.01, 0.0, 1000.0, unit="(mm/min)/(mm·update)", doc="integral "
                        "gain: cross-axis speed per mm of error summed over the updates")
    speed_limit_mm_min: float = bounded(3000.0, 0.0, 100000.0, lo_open=True, unit="mm/min",
                                        doc="the cross-axis speed is at most this")
    integral_limit_mm: float = bounded(50.0, 0.0, 10000.0, unit="mm", doc="the error's sum "
                                       "is at most this (anti-windup)")
    feed_forward: bool = param(True, doc="steer ahead along the seam's measured direction")

    def __post_init__(self) -> None:
        check_bounds(self)


@dataclass
class PIController:
    """Discrete PI with feed-forward, speed limit and anti-windup (see the module)."""

    params: TrackingParams = field(default_factory=TrackingParams)
    integral: float = 0.0

    def update(self, error_mm: float, feed_forward_mm_min: float = 0.0) -> float:
        """New x speed (mm/min) for the error ``error_mm``; NaN error (no seam) holds
        the feed-forward only and leaves the integral alone."""
        p = self.params
        ff = feed_forward_mm_min if p.feed_forward and np.isfinite(feed_forward_mm_min) else 0.0
        if not np.isfinite(error_mm):
            return float(np.clip(ff, -p.speed_limit_mm_min, p.speed_limit_mm_min))
        out = ff - (p.kp * error_mm + p.ki * (self.integral + error_mm))
        if abs(out) < p.speed_limit_mm_min:  # anti-windup: integrate only when unsaturated
            self.integral = float(np.clip(self.integral + error_mm, -p.integral_limit_mm,
                                          p.integral_limit_mm))
        return float(np.clip(out, -p.speed_limit_mm_min, p.speed_limit_mm_min))

    def reset(self) -> None:
        self.integral = 0.0


@dataclass(frozen=True)
class SeamOffset:
    """``error_mm``: the seam's x offset (world frame) from the point the image centre
    looks at, NaN without a seam at the centre column; ``slope``: the seam's direction
    dx/dy in the world frame there (NaN if unknown)."""

    error_mm: float
    slope: float


def seam_offset(groove, calibration, surface_point_cam: np.ndarray,
                surface_normal_cam: np.ndarray, lead_mm: float = 0.0,
                slope_window_mm: float = 1.5) -> SeamOffset:
    """Measure the tracking error from a groove detection (``core.vision.groove``) on the local
    surface plane through ``surface_point_cam`` with ``surface_normal_cam`` (camera
    frame, mm): the latest fused seam point, or the working plane before the first.

    The slope is taken ``lead_mm`` further along world y than the image centre: the part
    of the seam that will be under the camera when the command takes effect (the camera
    sees the seam ahead, so the feed-forward need not lag)."""
    cam = calibration.camera
    nan = SeamOffset(float("nan"), float("nan"))
    if not groove.valid or len(groove.pixels) < 2:
        return nan
    u, v = groove.pixels[:, 0], groove.pixels[:, 1]
    if not u[0] <= cam.cx <= u[-1]:
        return nan
    us = np.unique(np.r_[cam.cx, np.arange(u[0], u[-1] + 1e-9, 24.0)])
    uv = np.column_stack([us, np.interp(us, u, v)])
    rays = cam.rays(np.vstack([uv, [[cam.cx, cam.cy]]]), normalize=False)
    n = np.asarray(surface_normal_cam, dtype=np.float64)
    denom = rays @ n
    if np.any(np.abs(denom) < 1e-9):
        return nan
    P = rays * ((np.asarray(surface_point_cam) @ n) / denom)[:, None]
    R, t = calibration.T_world_camera[:3, :3], calibration.T_world_camera[:3, 3]
    W = P @ R.T + t
    seam, centre = W[:-1], W[-1]
    c = int(np.flatnonzero(us == cam.cx)[0])
    error = float(seam[c, 0] - centre[0])
    target = seam[c, 1] + lead_mm
    near = np.abs(seam[:, 1] - target) <= slope_window_mm
    if np.count_nonzero(near) < 3:  # the look-ahead leaves the image: the nearest stretch
        near = np.argsort(np.abs(seam[:, 1] - target))[:5]
    y, x = seam[near, 1], seam[near, 0]
    if np.ptp(y) < 1e-6:
        return SeamOffset(error, float("nan"))
    slope = float(np.polyfit(y, x, 1)[0])
    return SeamOffset(error, slope)
