"""Closed-form least-squares fits of short point runs (a line, a quadratic): numpy's
``polyfit`` costs tens of µs per call in scaling and LAPACK, these a few. Private to the
detectors (:mod:`core.vision.groove`, :mod:`core.vision.laser`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def line_fit(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Least-squares line y = slope·x + intercept (closed form; ≥ 2 distinct x)."""
    xm, ym = float(x.mean()), float(y.mean())
    dx = x - xm
    sxx = float(dx @ dx)
    slope = float(dx @ (y - ym)) / sxx if sxx > 0 else 0.0
    return slope, ym - slope * xm


@dataclass(frozen=True)
class Quadratic:
    """v(u) = a·t² + b·t + c with t = u − u0 (centred for conditioning)."""

    u0: float
    a: float
    b: float
    c: float

    @staticmethod
    def fit(u: np.ndarray, v: np.ndarray) -> Quadratic:
        """Least squares from the normal equations (closed form: a 3×3 solve by numpy's
        LAPACK costs more than the whole sum for a few hundred points)."""
        u0 = float(u.mean())
        t = u - u0
        t2 = t * t
        s1, s2, s3, s4 = float(t.sum()), float(t2.sum()), float(t2 @ t), float(t2 @ t2)
        b0, b1, b2 = float(v.sum()), float(t @ v), float(t2 @ v)
        s0 = float(u.size)
        # Cramer's rule on [[s4, s3, s2], [s3, s2, s1], [s2, s1, s0]]·(a, b, c) = (b2, b1, b0)
        m00, m01, m02 = s2 * s0 - s1 * s1, s3 * s0 - s1 * s2, s3 * s1 - s2 * s2
        det = s4 * m00 - s3 * m01 + s2 * m02
        if abs(det) < 1e-12 * max(s4 * s2 * s0, 1e-300):  # all u (nearly) equal
            return Quadratic(u0, 0.0, 0.0, b0 / max(s0, 1.0))
        a = (b2 * m00 - s3 * (b1 * s0 - s1 * b0) + s2 * (b1 * s1 - s2 * b0)) / det
        b = (s4 * (b1 * s0 - s1 * b0) - b2 * m01 + s2 * (s3 * b0 - b1 * s2)) / det
        c = (s4 * (s2 * b0 - s1 * b1) - s3 * (s3 * b0 - s1 * b2) + s2 * (s3 * b1 - s2 * b2)) / det
        return Quadratic(u0, a, b, c)

    def __call__(self, u: np.ndarray) -> np.ndarray:
        t = u - self.u0
        return (self.a * t + self.b) * t + self.c

    def slope(self, u: np.ndarray) -> np.ndarray:
        return 2.0 * self.a * (u - self.u0) + self.b
