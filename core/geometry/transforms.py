"""Rigid transforms as 4×4 homogeneous matrices (mm), named ``T_a_b`` (b into a)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation


def make_transform(rotation: ArrayLike | Rotation | None = None,
                   translation: ArrayLike | None = None) -> NDArray[np.float64]:
    """4×4 transform from a 3×3 rotation matrix (or a scipy ``Rotation``) and a 3-vector."""
    T = np.eye(4)
    if rotation is not None:
        R = rotation.as_matrix() if isinstance(rotation, Rotation) else np.asarray(rotation)
        T[:3, :3] = R
    if translation is not None:
        T[:3, 3] = np.asarray(translation, dtype=np.float64).reshape(3)
    return T


def translation(offset: ArrayLike) -> NDArray[np.float64]:
    """Pure translation by ``offset`` (2 or 3 components, missing z = 0), mm."""
    o = np.zeros(3)
    v = np.asarray(offset, dtype=np.float64).reshape(-1)
    o[: v.size] = v
    return make_transform(translation=o)


def invert(T: ArrayLike) -> NDArray[np.float64]:
    """Inverse of a rigid transform: ``T_b_a`` from ``T_a_b``."""
    T = np.asarray(T, dtype=np.float64)
    R, t = T[:3, :3], T[:3, 3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ t
    return out


def apply(T: ArrayLike, p: ArrayLike) -> NDArray[np.float64]:
    """Map points ``p`` (…×3, frame b) through ``T_a_b``; returns …×3 in frame a."""
    T = np.asarray(T, dtype=np.float64)
    p = np.asarray(p, dtype=np.float64)
    return p @ T[:3, :3].T + T[:3, 3]


def rotate(T: ArrayLike, v: ArrayLike) -> NDArray[np.float64]:
    """Rotate direction vectors ``v`` (…×3) by the rotation part of ``T``."""
    T = np.asarray(T, dtype=np.float64)
    return np.asarray(v, dtype=np.float64) @ T[:3, :3].T


def is_rigid(T: ArrayLike, tol: float = 1e-6) -> bool:
    """True if ``T`` is 4×4 with an orthonormal right-handed rotation and last row 0 0 0 1."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        return False
    R = T[:3, :3]
    return bool(
        np.allclose(R.T @ R, np.eye(3), atol=tol)
        and abs(np.linalg.det(R) - 1.0) < tol
        and np.allclose(T[3], [0, 0, 0, 1], atol=tol)
    )
