"""Scoring against ground truth: distances of points to a polyline (2D or 3D)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree


def polyline_distance(points: ArrayLike, polyline: ArrayLike) -> NDArray[np.float64]:
    """Distance from each point (N×D) to a polyline (M×D vertices): exact, to the nearest
    segment next to the nearest vertex (valid for polylines much denser than their
    curvature, as ground-truth polylines are). Returns N distances; inf if M = 0."""
    p = np.asarray(points, dtype=np.float64)
    line = np.asarray(polyline, dtype=np.float64)
    if len(line) == 0:
        return np.full(len(p), np.inf)
    if len(line) == 1:
        return np.linalg.norm(p - line[0], axis=1)
    _, k = cKDTree(line).query(p)
    best = np.full(len(p), np.inf)
    for a_idx in (k - 1, k):
        a_idx = np.clip(a_idx, 0, len(line) - 2)
        a, b = line[a_idx], line[a_idx + 1]
        ab = b - a
        t = np.clip(np.sum((p - a) * ab, axis=1) / np.maximum(np.sum(ab * ab, axis=1), 1e-300),
                    0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(p - (a + t[:, None] * ab), axis=1))
    return best
