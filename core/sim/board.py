"""Calibration images from the digital twin: a chessboard seen by the sensor's camera,
optionally lit by the cross-line laser, with exact ground truth (the board pose).

The board is rendered analytically: every pixel's ray meets the board plane; the
checker pattern is box-filtered over the pixel's footprint on the board (anti-aliased
edges, so that corner positions are unbiased), then optics blur and shot + read noise.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from core.formats.calibfile import LaserPlane
from core.geometry.camera import CameraModel


@dataclass(frozen=True)
class BoardSpec:
    """A printed chessboard: ``cols`` × ``rows`` inner corners, ``square_mm`` squares,
    one square of white margin around the pattern. Board frame: origin at the first
    inner corner, x along a row of corners, z into the board."""

    cols: int = 9
    rows: int = 6
    square_mm: float = 1.0


@dataclass
class BoardRenderer:
    """Renders board views for one camera (the pixel rays are computed once)."""

    camera: CameraModel
    board: BoardSpec = field(default_factory=BoardSpec)
    white: float = 200.0  # DN of the white squares under the LED light
    black: float = 25.0
    background: float = 8.0
    read_noise: float = 1.2  # DN
    electrons_per_dn: float = 12.0
    psf_sigma_px: float = 0.5
    _rays: NDArray[np.float64] | None = None

    def rays(self) -> NDArray[np.float64]:
        if self._rays is None:
            self._rays = self.camera.pixel_grid_rays(normalize=False)  # H×W×3, z = 1
        return self._rays

    def render(self, T_camera_board: NDArray, rng: np.random.Generator, *,
               lit: bool = True, laser_planes: tuple[LaserPlane, ...] = (),
               laser_sigma_mm: float = 0.035, laser_peak: float = 230.0) -> np.ndarray:
        """One 8-bit view of the board at pose ``T_camera_board`` (board into camera).

        ``lit``: LED on (the pattern at full contrast) or off (a faint pattern, as in a
        laser frame); ``laser_planes``: laser sheets drawn where they cross the board.
        """
        b = self.board
        R, t = T_camera_board[:3, :3], T_camera_board[:3, 3]
        n = R[:, 2]
        S = self.rays()
        denom = S @ n
        with np.errstate(divide="ignore", invalid="ignore"):
            depth = (t @ n) / denom  # ray parameter (z, as rays have z = 1)
        X = S * depth[..., None]  # board plane points, camera frame
        B = (X - t) @ R  # board frame
        bx, by = B[..., 0], B[..., 1]
        # the pixel's footprint along each board axis (mm): the box filter's width
        dxr, dxc = np.gradient(bx)
        dyr, dyc = np.gradient(by)
        a = b.square_mm
        checker = _edge_soft(bx, np.abs(dxr) + np.abs(dxc), a) * \
            _edge_soft(by, np.abs(dyr) + np.abs(dyc), a)  # +1 / −1 squares
        # the pattern spans [-a, (cols)·a] × [-a, (rows)·a]; a margin of one square
        inside_pattern = (bx > -a) & (bx < b.cols * a) & (by > -a) & (by < b.rows * a)
        on_board = (bx > -2 * a) & (bx < (b.cols + 1) * a) & (by > -2 * a) & \
            (by < (b.rows + 1) * a) & (depth > 0)
        value = np.where(inside_pattern, 0.5 * (1.0 - checker), 1.0)  # 1 white, 0 black
        scale = 1.0 if lit else 0.12
        image = np.where(on_board, (self.black + (self.white - self.black) * value) * scale,
                         self.background).astype(np.float32)
        for plane in laser_planes:
            dist = X @ plane.normal - plane.d
            sheet = laser_peak * np.exp(-0.5 * (dist / laser_sigma_mm) ** 2)
            image += np.where(on_board, sheet, 0.0).astype(np.float32)
        image = cv2.GaussianBlur(image, (0, 0), self.psf_sigma_px)
        electrons = np.maximum(image, 0.0) * self.electrons_per_dn
        noisy = rng.poisson(electrons).astype(np.float32) / self.electrons_per_dn
        noisy += rng.normal(0.0, self.read_noise, noisy.shape).astype(np.float32)
        return np.clip(np.rint(noisy), 0, 255).astype(np.uint8)


def _edge_soft(coord: NDArray, width: NDArray, a: float) -> NDArray:
    """The square wave ±1 (even/odd squares of size ``a``) box-filtered over ``width``:
    sign · min(2·(distance to the nearest edge) / width, 1), exact for a 1-D pattern."""
    k = np.floor(coord / a)
    sign = np.where(np.mod(k, 2.0) == 0.0, 1.0, -1.0)
    to_edge = np.minimum(coord - k * a, (k + 1) * a - coord)
    return sign * np.minimum(2.0 * to_edge / np.maximum(width, 1e-9), 1.0)
