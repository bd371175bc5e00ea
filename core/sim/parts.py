"""Exact workpiece geometry in each part's own frame (mm).

A part is a height field ``z = h(x, y)`` (the plate surface, material below) with a butt
joint seam ``x = c(y)`` running along y, the travel direction. Every function is
vectorised over numpy arrays of any shape.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


class Part(ABC):
    """Surface and seam of one workpiece, in the part frame (mm)."""

    #: y interval (mm) over which the seam exists; the plate extends beyond it.
    seam_span: tuple[float, float]

    @abstractmethod
    def height(self, x: ArrayLike, y: ArrayLike) -> Array:
        """Surface height z (mm) at (x, y)."""

    @abstractmethod
    def gradient(self, x: ArrayLike, y: ArrayLike) -> tuple[Array, Array]:
        """(∂h/∂x, ∂h/∂y) at (x, y)."""

    @abstractmethod
    def seam_x(self, y: ArrayLike) -> Array:
        """x (mm) of the seam centre line at y."""

    @abstractmethod
    def seam_slope(self, y: ArrayLike) -> Array:
        """dc/dy of the seam centre line at y (one-sided from above at a corner)."""

    def normal(self, x: ArrayLike, y: ArrayLike) -> Array:
        """Unit surface normal (…×3), out of the material (+z side)."""
        hx, hy = self.gradient(x, y)
        n = np.stack([-hx, -hy, np.ones_like(hx)], axis=-1)
        return n / np.linalg.norm(n, axis=-1, keepdims=True)

    def seam_distance(self, x: ArrayLike, y: ArrayLike) -> Array:
        """Signed distance (mm, in the plate's xy-plane) of (x, y) from the seam line.

        Perpendicular to the local seam direction: zero exactly on the seam.
        """
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        slope = self.seam_slope(y)
        return (x - self.seam_x(y)) / np.sqrt(1.0 + slope * slope)

    def seam_points(self, y: ArrayLike) -> Array:
        """Seam centre points (…×3) on the surface at the given y values."""
        y = np.asarray(y, dtype=np.float64)
        x = self.seam_x(y)
        return np.stack([x, y, self.height(x, y)], axis=-1)


@dataclass(frozen=True)
class FlatPart(Part):
    """Flat plate z = 0 with a straight seam x = 0."""

    seam_span: tuple[float, float] = (-20.0, 140.0)

    def height(self, x: ArrayLike, y: ArrayLike) -> Array:
        return np.zeros(np.broadcast(np.asarray(x), np.asarray(y)).shape)

    def gradient(self, x: ArrayLike, y: ArrayLike) -> tuple[Array, Array]:
        z = self.height(x, y)
        return z, z.copy()

    def seam_x(self, y: ArrayLike) -> Array:
        return np.zeros_like(np.asarray(y, dtype=np.float64))

    def seam_slope(self, y: ArrayLike) -> Array:
        return np.zeros_like(np.asarray(y, dtype=np.float64))


@dataclass(frozen=True)
class SCurvePart(FlatPart):
    """Flat plate with a sinusoidal S-curve seam x = A sin(2π y / λ)."""

    amplitude: float = 3.0
    wavelength: float = 60.0
    seam_span: tuple[float, float] = (-20.0, 110.0)

    def seam_x(self, y: ArrayLike) -> Array:
        y = np.asarray(y, dtype=np.float64)
        return self.amplitude * np.sin(2 * np.pi * y / self.wavelength)

    def seam_slope(self, y: ArrayLike) -> Array:
        y = np.asarray(y, dtype=np.float64)
        k = 2 * np.pi / self.wavelength
        return self.amplitude * k * np.cos(k * y)


@dataclass(frozen=True)
class PolylinePart(FlatPart):
    """Flat plate with a polyline seam through ``vertices`` [(y, x), ...] (sharp corners)."""

    vertices: tuple[tuple[float, float], ...] = ((-20.0, 0.0), (40.0, 0.0), (70.0, 14.0),
                                                  (130.0, 14.0))
    seam_span: tuple[float, float] = (-20.0, 130.0)

    def seam_x(self, y: ArrayLike) -> Array:
        vy, vx = np.array(self.vertices).T
        y = np.asarray(y, dtype=np.float64)
        # linear extrapolation of the end segments
        x = np.interp(y, vy, vx)
        lo = y < vy[0]
        hi = y > vy[-1]
        x = np.where(lo, vx[0] + (y - vy[0]) * (vx[1] - vx[0]) / (vy[1] - vy[0]), x)
        return np.where(hi, vx[-1] + (y - vy[-1]) * (vx[-1] - vx[-2]) / (vy[-1] - vy[-2]), x)

    def seam_slope(self, y: ArrayLike) -> Array:
        vy, vx = np.array(self.vertices).T
        slopes = np.diff(vx) / np.diff(vy)
        seg = np.clip(np.searchsorted(vy, np.asarray(y, dtype=np.float64), side="right") - 1,
                      0, len(slopes) - 1)
        return slopes[seg]

    def seam_distance(self, x: ArrayLike, y: ArrayLike) -> Array:
        """Exact signed distance to the polyline (nearest segment), sign from the side."""
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        vy, vx = np.array(self.vertices).T
        best = np.full(np.broadcast(x, y).shape, np.inf)
        for i in range(len(vy) - 1):
            ay, ax, by, bx = vy[i], vx[i], vy[i + 1], vx[i + 1]
            dy, dx = by - ay, bx - ax
            t = ((y - ay) * dy + (x - ax) * dx) / (dy * dy + dx * dx)
            if i > 0:
                t = np.maximum(t, 0.0)
            if i < len(vy) - 2:
                t = np.minimum(t, 1.0)
            dist = np.hypot(y - (ay + t * dy), x - (ax + t * dx))
            best = np.minimum(best, dist)
        side = np.sign(x - self.seam_x(y))
        return side * best


@dataclass(frozen=True)
class SaddlePart(Part):
    """The paper's sample: a cylindrical surface with a seam that is the intersection of
    two cylinders.

    Surface: cylinder of radius ``surface_radius`` with its axis along x at
    y = ``centre_y``, top at z = 0 (the surface tilts by atan(30/√(R²−30²)) ≈ 22° and
    falls 5.8 mm at ±30 mm from the top). Seam: where the plate meets a vertical cylinder
    of radius ``seam_radius`` (axis along z), an arc in the xy-plane.
    """

    surface_radius: float = 80.0
    seam_radius: float = 150.0
    centre_y: float = 30.0
    seam_span: tuple[float, float] = (-20.0, 80.0)

    def height(self, x: ArrayLike, y: ArrayLike) -> Array:
        x = np.asarray(x, dtype=np.float64)
        dy = np.asarray(y, dtype=np.float64) - self.centre_y
        R = self.surface_radius
        r2 = np.minimum(dy * dy, (0.999 * R) ** 2) + 0.0 * x
        return np.sqrt(R * R - r2) - R

    def gradient(self, x: ArrayLike, y: ArrayLike) -> tuple[Array, Array]:
        x = np.asarray(x, dtype=np.float64)
        dy = np.clip(np.asarray(y, dtype=np.float64) - self.centre_y,
                     -0.999 * self.surface_radius, 0.999 * self.surface_radius) + 0.0 * x
        hy = -dy / np.sqrt(self.surface_radius ** 2 - dy * dy)
        return np.zeros_like(hy), hy

    def seam_x(self, y: ArrayLike) -> Array:
        dy = np.asarray(y, dtype=np.float64) - self.centre_y
        R = self.seam_radius
        return np.sqrt(R * R - np.minimum(dy * dy, (0.999 * R) ** 2)) - R

    def seam_slope(self, y: ArrayLike) -> Array:
        dy = np.asarray(y, dtype=np.float64) - self.centre_y
        R = self.seam_radius
        return -dy / np.sqrt(R * R - np.minimum(dy * dy, (0.999 * R) ** 2))
