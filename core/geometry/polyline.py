"""Points against a polyline (2D or 3D): the nearest point on it and the distance to it,
exact, in O((N + M) log N). Used to score against ground truth and to compare paths."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree


def _project(p: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64]
             ) -> NDArray[np.float64]:
    """The points of segments a→b (…×D) nearest to p (…×D)."""
    ab = b - a
    L2 = np.maximum(np.einsum("...j,...j->...", ab, ab), 1e-18)
    t = np.clip(np.einsum("...j,...j->...", p - a, ab) / L2, 0.0, 1.0)
    return np.asarray(a + t[..., None] * ab, dtype=np.float64)


def nearest_on_polyline(points: ArrayLike, polyline: ArrayLike, k: int = 16
                        ) -> NDArray[np.float64]:
    """For each point (M×D) its nearest point on the polyline (N×D vertices, N ≥ 1): the
    segments next to the k nearest vertices (a KD-tree), exact because a segment nearer
    than the nearest vertex has an end within that distance plus half the longest
    segment; points where the k vertices do not reach that far are searched by a ball.
    Returns M×D, in the points' frame and unit."""
    pts = np.asarray(points, dtype=np.float64)
    poly = np.asarray(polyline, dtype=np.float64)
    n = len(poly)
    if n == 0:
        raise ValueError("a polyline needs at least one vertex")
    if n == 1 or len(pts) == 0:
        return np.broadcast_to(poly[0], pts.shape).copy() if n == 1 else pts.copy()
    seg_len = np.linalg.norm(np.diff(poly, axis=0), axis=1)
    half = 0.5 * float(seg_len.max())
    tree = cKDTree(poly)
    k = min(k, n)
    dk, ik = tree.query(pts, k=k)
    dk, ik = dk.reshape(len(pts), k), ik.reshape(len(pts), k)
    segs = np.clip(np.concatenate([ik - 1, ik], axis=1), 0, n - 2)  # M×2k
    q = _project(pts[:, None, :], poly[segs], poly[segs + 1])
    d = np.linalg.norm(q - pts[:, None, :], axis=2)
    out = q[np.arange(len(pts)), np.argmin(d, axis=1)]
    unsure = np.flatnonzero((k < n) & (dk[:, -1] < dk[:, 0] + half))
    for m in unsure:  # rare: many vertices close together (a dense or folded path)
        near = np.array(tree.query_ball_point(pts[m], dk[m, 0] + half), dtype=np.intp)
        cand = np.unique(np.clip(np.concatenate([near - 1, near]), 0, n - 2))
        qm = _project(pts[m][None], poly[cand], poly[cand + 1])
        out[m] = qm[np.argmin(np.linalg.norm(qm - pts[m], axis=1))]
    return out


def polyline_distance(points: ArrayLike, polyline: ArrayLike) -> NDArray[np.float64]:
    """Distance from each point (N×D) to a polyline (M×D vertices), exact (see
    :func:`nearest_on_polyline`). Returns N distances in the points' unit; inf if M = 0."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, np.shape(points)[-1])
    if len(np.asarray(polyline)) == 0:
        return np.full(len(p), np.inf)
    return np.asarray(np.linalg.norm(p - nearest_on_polyline(p, polyline), axis=1),
                      dtype=np.float64)
