"""Compiled inverse of OpenCV's 4/5-coefficient lens model (private to core.geometry.camera).

Newton's method on the distortion equations, started at the distorted coordinates; a
point that has not converged to the pixel tolerance is reported, and the caller falls
back to OpenCV's iterative undistortion with Gauss-Newton refinement for it.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray


@numba.njit(cache=True, nogil=True)
def undistort(uv: NDArray, fx: float, fy: float, cx: float, cy: float, k1: float,
              k2: float, p1: float, p2: float, k3: float, tol_px: float
              ) -> tuple[NDArray, NDArray]:
    """Normalized coordinates (N×2) of pixels ``uv`` (N×2), and a mask of the points
    whose reprojection did not converge to ``tol_px`` within 30 Newton steps."""
    n = uv.shape[0]
    out = np.empty((n, 2))
    bad = np.zeros(n, np.bool_)
    tol2 = tol_px * tol_px
    for i in range(n):
        xd = (uv[i, 0] - cx) / fx
        yd = (uv[i, 1] - cy) / fy
        x, y = xd, yd
        ok = False
        for _ in range(30):
            r2 = x * x + y * y
            radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
            ex = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x) - xd
            ey = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y - yd
            if (ex * fx) ** 2 + (ey * fy) ** 2 <= tol2:
                ok = True
                break
            g = 2.0 * (k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2))  # d radial / dx = g·x
            j00 = radial + g * x * x + 2.0 * p1 * y + 6.0 * p2 * x
            j01 = g * x * y + 2.0 * p1 * x + 2.0 * p2 * y
            j11 = radial + g * y * y + 6.0 * p1 * y + 2.0 * p2 * x
            det = j00 * j11 - j01 * j01
            if det == 0.0 or not np.isfinite(det):
                break
            x -= (j11 * ex - j01 * ey) / det
            y -= (j00 * ey - j01 * ex) / det
        out[i, 0], out[i, 1] = x, y
        bad[i] = not ok
    return out, bad
