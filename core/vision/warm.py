"""Loading the compiled kernels ahead of use: the first frame of a session (or of a batch
worker) then does not wait for them (loading the groove's, the stripes' and the
fusion's from their cache takes a fraction of a second; compiling them, the first time
after an install, tens of seconds)."""

from __future__ import annotations

import cv2
import numpy as np

from core.formats.calibfile import Calibration, LaserPlane
from core.geometry.camera import CameraModel

#: the warm-up's scene: a plate 30 mm before a 1600×1200 camera, a dark groove across the
#: image's middle, two laser planes crossing it (their stripes at about ±43°)
_Z_MM = 30.0
_CALIBRATION = Calibration(
    camera=CameraModel((1600, 1200), np.array([[2400.0, 0.0, 800.0], [0.0, 2400.0, 600.0],
                                               [0.0, 0.0, 1.0]])),
    laser_planes=tuple(LaserPlane(n / np.linalg.norm(n), d) for n, d in (
        (np.array([-0.58, 0.616, 0.533]), 15.9), (np.array([-0.619, -0.609, 0.495]), 14.9))))


def _frames() -> tuple[np.ndarray, np.ndarray]:
    """The scene's LED frame (a groove at rows 598-602, covered over 24 px as by a tack
    weld: bridged) and laser frame (two stripes)."""
    led = np.full((1200, 1600), 200, np.uint8)
    led[598:603] = 20
    led[596:605, 1000:1024] = 200
    laser = np.full((1200, 1600), 8, np.uint8)
    cam = _CALIBRATION.camera
    u = np.arange(0, 1600, 8, dtype=np.float64)
    for plane in _CALIBRATION.laser_planes:
        n, d = plane.normal, plane.d
        x = (u - cam.cx) / cam.fx  # n·(x, y, 1)·Z = d on the plate
        y = (d / _Z_MM - n[2] - n[0] * x) / n[1]
        pts = np.stack([u, cam.fy * y + cam.cy], axis=1)
        cv2.polylines(laser, [np.round(pts).astype(np.int32)], False, 230, 5)
    return led, cv2.GaussianBlur(laser, (0, 0), 1.2)


def warm_kernels() -> None:
    """Run the groove detector, the stripes' extraction and triangulation, and the fusion
    once on a synthetic scene, so that their compiled kernels are loaded from their
    cache (or compiled) now."""
    from core.vision.fusion import fuse, laser_near
    from core.vision.groove import detect_groove
    from core.vision.laser import extract_stripes, triangulate

    try:
        led, laser = _frames()
        groove = detect_groove(led)
        points = triangulate(extract_stripes(laser, _CALIBRATION), _CALIBRATION)
        stage = np.zeros(3)
        fuse(groove, laser_near([(points, stage)], _CALIBRATION, stage), _CALIBRATION)
    except Exception:  # warming only
        pass
