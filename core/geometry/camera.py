"""Pinhole camera with OpenCV lens distortion.

Frames and units follow ``docs/formats.md``: the camera frame {C} is OpenCV's
(x right, y down, z forward), pixel ``[u, v]`` has the centre of the top-left pixel at
``[0, 0]``, lengths are millimetres.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from core.geometry import _lens

_DIST_SIZES = (4, 5, 8, 12, 14)
#: Pixel reprojection tolerance of the iterative undistortion.
RAY_TOLERANCE_PX = 1e-6


def _undistort_normalized(uv: NDArray[np.float64], K: NDArray[np.float64],
                          dist: NDArray[np.float64]) -> NDArray[np.float64]:
    """OpenCV's iterative undistortion, run to convergence; uv N×2 px → N×2 normalized."""
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, RAY_TOLERANCE_PX)
    src = uv.reshape(-1, 1, 2)
    undistort_iter = getattr(cv2, "undistortPointsIter", None)  # OpenCV 4.x name
    if undistort_iter is not None:
        out = undistort_iter(src, K, dist, None, None, criteria)
    else:  # OpenCV 5 takes the criteria in undistortPoints itself
        out = cv2.undistortPoints(src, K, dist, criteria=criteria)
    return out.reshape(-1, 2).astype(np.float64)


@dataclass(frozen=True)
class CameraModel:
    """Intrinsics of one camera: ``K`` (3×3, px) and OpenCV ``dist`` coefficients.

    ``image_size`` is ``(width, height)`` in pixels.
    """

    image_size: tuple[int, int]
    K: NDArray[np.float64]
    dist: NDArray[np.float64] = field(default_factory=lambda: np.zeros(5))

    def __post_init__(self) -> None:
        K = np.asarray(self.K, dtype=np.float64)
        dist = np.asarray(self.dist, dtype=np.float64).reshape(-1)
        if K.shape != (3, 3) or not np.all(np.isfinite(K)):
            raise ValueError(f"camera matrix must be a finite 3×3 array, got shape {K.shape}")
        if K[0, 0] <= 0 or K[1, 1] <= 0:
            raise ValueError("camera matrix focal lengths fx, fy must be positive")
        if dist.size not in _DIST_SIZES or not np.all(np.isfinite(dist)):
            raise ValueError("distortion must have 4, 5, 8, 12 or 14 finite values, "
                             f"got {dist.size}")
        w, h = (int(v) for v in self.image_size)
        if w <= 0 or h <= 0:
            raise ValueError(f"image_size must be positive [width, height], got {self.image_size}")
        K.setflags(write=False)
        dist.setflags(write=False)
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "dist", dist)
        object.__setattr__(self, "image_size", (w, h))

    @property
    def width(self) -> int:
        return self.image_size[0]

    @property
    def height(self) -> int:
        return self.image_size[1]

    @property
    def fx(self) -> float:
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        return float(self.K[1, 1])

    @property
    def cx(self) -> float:
        return float(self.K[0, 2])

    @property
    def cy(self) -> float:
        return float(self.K[1, 2])

    def project(self, p_cam: ArrayLike) -> NDArray[np.float64]:
        """Project points ``p_cam`` (…×3, camera frame, mm) to pixels (…×2, ``[u, v]``).

        Points on or behind the camera plane (z ≤ 0) give NaN.
        """
        p = np.asarray(p_cam, dtype=np.float64)
        if p.shape[-1] != 3:
            raise ValueError(f"p_cam must have shape (..., 3), got {p.shape}")
        flat = p.reshape(-1, 3)
        out = np.full((flat.shape[0], 2), np.nan)
        front = flat[:, 2] > 0
        if np.any(front):
            q = flat[front]
            out[front] = self._distort_to_pixels(q[:, :2] / q[:, 2:3])
        return out.reshape(*p.shape[:-1], 2)

    def _distort_to_pixels(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        """Normalized coordinates (N×2) to pixels: OpenCV's model, in numpy for the
        4/5-coefficient models (same formula as cv2.projectPoints), OpenCV otherwise."""
        d = self.dist
        if d.size > 5:
            p = np.concatenate([xy, np.ones((xy.shape[0], 1))], axis=1)
            uv, _ = cv2.projectPoints(p.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), self.K, d)
            return np.asarray(uv.reshape(-1, 2), dtype=np.float64)
        k1, k2, p1, p2 = d[:4]
        k3 = d[4] if d.size == 5 else 0.0
        x, y = xy[:, 0], xy[:, 1]
        r2 = x * x + y * y
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
        yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
        K = self.K
        # (as cv2.projectPoints: the skew entry K[0, 1] is not used)
        return np.stack([K[0, 0] * xd + K[0, 2], K[1, 1] * yd + K[1, 2]], axis=1)

    def normalized(self, uv: ArrayLike) -> NDArray[np.float64]:
        """Undistorted normalized coordinates ``(x/z, y/z)`` (…×2) of pixels ``uv`` (…×2).

        For the 4/5-coefficient models, Newton's method on the model itself (compiled,
        to 1e-4 px reprojection); any pixel where it does not converge, and the 8/12/14-
        coefficient models, go through OpenCV's iterative undistortion run to convergence
        and Gauss-Newton refinement. Accurate to 1e-3 px everywhere in the image.
        """
        uv = np.asarray(uv, dtype=np.float64)
        if uv.shape[-1] != 2:
            raise ValueError(f"uv must have shape (..., 2), got {uv.shape}")
        flat = uv.reshape(-1, 2)
        if flat.shape[0] == 0:
            return np.zeros((*uv.shape[:-1], 2))
        d = self.dist
        if d.size <= 5:  # compiled Newton inverse of the same model; OpenCV where it fails
            k3 = float(d[4]) if d.size == 5 else 0.0
            xy, bad = _lens.undistort(np.ascontiguousarray(flat), self.fx, self.fy, self.cx,
                                      self.cy, float(d[0]), float(d[1]), float(d[2]),
                                      float(d[3]), k3, 1e-4)
            if np.any(bad):
                xy[bad] = self._refine(_undistort_normalized(flat[bad], self.K, d), flat[bad])
        else:
            xy = self._refine(_undistort_normalized(flat, self.K, d), flat)
        return xy.reshape(*uv.shape[:-1], 2)

    def rays(self, uv: ArrayLike, normalize: bool = True) -> NDArray[np.float64]:
        """Ray directions (…×3, camera frame) through pixels ``uv`` (…×2).

        Unit vectors if ``normalize`` (default), otherwise scaled so that z = 1.
        """
        xy = self.normalized(uv)
        d = np.concatenate([xy, np.ones((*xy.shape[:-1], 1))], axis=-1)
        if normalize:
            d /= np.linalg.norm(d, axis=-1, keepdims=True)
        return d

    def pixel_grid_rays(self, step: int = 1, normalize: bool = True) -> NDArray[np.float64]:
        """Rays through a regular pixel grid, shape (rows, cols, 3), every ``step`` px."""
        u = np.arange(0, self.width, step, dtype=np.float64)
        v = np.arange(0, self.height, step, dtype=np.float64)
        uu, vv = np.meshgrid(u, v)
        return self.rays(np.stack([uu, vv], axis=-1), normalize=normalize)

    def _project_normalized(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        return self._distort_to_pixels(xy)

    def _refine(self, xy: NDArray[np.float64], uv: NDArray[np.float64],
                tol_px: float = 1e-4, max_iter: int = 10) -> NDArray[np.float64]:
        """Gauss-Newton on the reprojection error for points OpenCV left inexact."""
        xy = xy.copy()
        for _ in range(max_iter):
            r = self._project_normalized(xy) - uv
            bad = np.linalg.norm(r, axis=1) > tol_px
            bad &= np.all(np.isfinite(xy), axis=1)
            if not np.any(bad):
                break
            x = xy[bad]
            h = 1e-7
            base = self._project_normalized(x)
            jx = (self._project_normalized(x + np.array([h, 0.0])) - base) / h
            jy = (self._project_normalized(x + np.array([0.0, h])) - base) / h
            J = np.stack([jx, jy], axis=2)  # N×2×2, d(uv)/d(xy)
            step = np.linalg.solve(J, -r[bad][..., None])[..., 0]
            xy[bad] = x + step
        return xy
