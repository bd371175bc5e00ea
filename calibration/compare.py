"""How a calibration differs from another (the one in use, before activating a new one):
the focal length (%), the principal point (px), the laser planes (angle °, offset mm,
each matched to the other's nearest by direction) and the hand-eye (rotation °,
translation mm)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from core.formats.calibfile import Calibration


@dataclass(frozen=True)
class CalibrationChange:
    """``b`` against ``a``: ``focal_pct`` the larger of |fx_b/fx_a − 1|, |fy_b/fy_a − 1|
    (%), ``principal_px`` the principal point's move, ``plane_deg`` / ``plane_mm`` the
    worst plane's angle and offset change (None when either has no planes or their
    counts differ), ``hand_eye_deg`` / ``hand_eye_mm`` of T_world_camera, and
    ``image_size_changed``."""

    focal_pct: float
    principal_px: float
    plane_deg: float | None
    plane_mm: float | None
    hand_eye_deg: float
    hand_eye_mm: float
    image_size_changed: bool


def calibration_change(a: Calibration, b: Calibration) -> CalibrationChange:
    ca, cb = a.camera, b.camera
    focal = 100.0 * max(abs(cb.fx / ca.fx - 1.0), abs(cb.fy / ca.fy - 1.0))
    principal = float(np.hypot(cb.cx - ca.cx, cb.cy - ca.cy))
    plane_deg = plane_mm = None
    if a.laser_planes and len(a.laser_planes) == len(b.laser_planes):
        plane_deg, plane_mm = 0.0, 0.0
        for q in b.laser_planes:
            p = max(a.laser_planes, key=lambda r: abs(float(r.normal @ q.normal)))
            sign = 1.0 if float(p.normal @ q.normal) >= 0 else -1.0
            angle = np.arctan2(float(np.linalg.norm(np.cross(p.normal, q.normal))),
                               abs(float(p.normal @ q.normal)))  # exact near 0
            plane_deg = max(plane_deg, float(np.degrees(angle)))
            plane_mm = max(plane_mm, abs(sign * q.d - p.d))
    Ta, Tb = a.T_world_camera, b.T_world_camera
    rot = float(np.degrees(Rotation.from_matrix(Ta[:3, :3].T @ Tb[:3, :3]).magnitude()))
    return CalibrationChange(focal, principal, plane_deg, plane_mm, rot,
                             float(np.linalg.norm(Tb[:3, 3] - Ta[:3, 3])),
                             ca.image_size != cb.image_size)
