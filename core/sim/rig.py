"""The simulated sensor head: camera, its mounting ahead of the torch, and the cross-line
laser. Its exact calibration is the ground truth the real pipeline is scored against.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from core.formats.calibfile import Calibration, LaserPlane
from core.geometry import transforms
from core.geometry.camera import CameraModel


@dataclass(frozen=True)
class SimRig:
    """Sensor geometry: ``camera``, ``T_world_camera`` (camera into the torch-fixed world
    frame, mm), laser planes in the camera frame, the laser emitter position ``emitter_cam``
    (mm, camera frame) and the light-sheet thickness ``laser_sigma`` (Gaussian σ, mm)."""

    camera: CameraModel
    T_world_camera: NDArray[np.float64]
    laser_planes: tuple[LaserPlane, ...]
    emitter_cam: NDArray[np.float64]
    laser_sigma: float = 0.035

    def calibration(self) -> Calibration:
        """The exact calibration of this rig."""
        return Calibration(self.camera, self.laser_planes, self.T_world_camera,
                           {"source": "seamteach simulator (exact)"})


def _plane_through(emitter: np.ndarray, point: np.ndarray, direction: np.ndarray) -> LaserPlane:
    """Plane through the emitter containing the line ``point + t·direction``, d > 0."""
    n = np.cross(point - emitter, direction)
    n /= np.linalg.norm(n)
    d = float(n @ point)
    if d < 0:
        n, d = -n, -d
    return LaserPlane(n, d)


def default_rig(working_distance: float = 30.0, camera_ahead: float = 40.0) -> SimRig:
    """The paper-like rig.

    Camera 1600×1200 px, f ≈ 2400 px (12.5 µm/px at 30 mm), mild distortion, mounted
    ``camera_ahead`` mm ahead of the torch along +y, looking down with a ~2.5° tilt; its
    x axis runs along the travel direction, so the seam crosses the image left to right.
    The cross-line laser sits 24 mm behind the lens along the travel direction (camera
    −x): its two planes make an X at ±45° in the image, both crossing the seam, neither
    through the optical centre; as the working distance changes the X slides along the
    seam instead of off it.
    """
    K = np.array([[2402.5, 0.0, 803.2], [0.0, 2398.8, 596.7], [0.0, 0.0, 1.0]])
    dist = np.array([-0.045, 0.12, 0.0004, -0.0003, 0.0])
    camera = CameraModel((1600, 1200), K, dist)
    # camera x → world +y (travel), camera y → world +x, camera z → world −z (down)
    R_nominal = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    tilt = Rotation.from_euler("xyz", [2.5, -1.2, 0.8], degrees=True).as_matrix()
    R = R_nominal @ tilt
    T_world_camera = transforms.make_transform(R, [0.4, camera_ahead, working_distance])
    # where the optical axis meets the reference surface z_W = 0
    axis_w = R[:, 2]
    centre_w = T_world_camera[:3, 3] + axis_w * (-working_distance / axis_w[2])
    T_camera_world = transforms.invert(T_world_camera)
    c0 = transforms.apply(T_camera_world, centre_w)
    n_ref = transforms.rotate(T_camera_world, [0.0, 0.0, 1.0])
    emitter = np.array([-24.0, 1.5, 2.0])
    planes = []
    for sign, shift in ((1.0, 0.15), (-1.0, -0.1)):
        direction = np.array([1.0, sign, 0.0]) / np.sqrt(2.0)
        direction -= (direction @ n_ref) * n_ref
        direction /= np.linalg.norm(direction)
        point = c0 + shift * np.array([1.0, 0.0, 0.0])
        planes.append(_plane_through(emitter, point, direction))
    return SimRig(camera, T_world_camera, tuple(planes), emitter)
