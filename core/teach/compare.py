"""Comparing two taught paths: how far one lies from the other, point by point, and the
rigid motion between them (e.g. before/after an assembly change)."""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from core.geometry.polyline import nearest_on_polyline


@dataclass(frozen=True)
class Comparison:
    """``deviation_mm``: per point of the other path (M), its distance to the reference
    polyline; ``offset``: M×3 vectors from the nearest reference point (mm); summary:
    ``max_mm``, ``rms_mm``, ``mean_offset_mm`` (3), and ``rotation_deg`` / ``rotation_axis``
    of the best rigid fit of the other path onto its nearest reference points (for a
    straight path the rotation about its own direction is undetermined and reported as
    none)."""

    deviation_mm: NDArray[np.float64]
    offset: NDArray[np.float64]
    max_mm: float
    rms_mm: float
    mean_offset_mm: NDArray[np.float64]
    rotation_deg: float
    rotation_axis: NDArray[np.float64]


def compare_paths(reference: NDArray, other: NDArray) -> Comparison:
    """Compare ``other`` (M×3 mm) against ``reference`` (N×3 mm, a polyline, N ≥ 2)."""
    reference = np.asarray(reference, dtype=np.float64)
    other = np.asarray(other, dtype=np.float64)
    if len(reference) < 2 or len(other) < 1:
        raise ValueError("a comparison needs a reference of 2 points and another path")
    near = nearest_on_polyline(other, reference)
    offset = other - near
    dev = np.linalg.norm(offset, axis=1)
    rot_deg, axis = 0.0, np.array([0.0, 0.0, 1.0])
    if len(other) >= 3:
        a, b = near - near.mean(axis=0), other - other.mean(axis=0)
        if np.linalg.matrix_rank(a, tol=1e-6) >= 1:
            with warnings.catch_warnings():  # a straight path: its own axis is free
                warnings.simplefilter("ignore", UserWarning)
                r, _ = Rotation.align_vectors(b, a)
            rv = r.as_rotvec()
            rot_deg = float(np.degrees(np.linalg.norm(rv)))
            if rot_deg > 0:
                axis = rv / np.linalg.norm(rv)
    return Comparison(dev, offset, float(dev.max()), float(np.sqrt(np.mean(dev**2))),
                      offset.mean(axis=0), rot_deg, axis)
