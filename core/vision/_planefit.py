"""Compiled kernels of the fusion: Gaussian-weighted plane fits per ray, and the normal
field. Private to :mod:`core.vision.fusion`, which documents the method.

Numba loops, because the work is a few dozen small fits per frame: as numpy array
expressions it is dominated by the per-call overhead of ~150 array operations, here it
is one pass over the points near each ray. Frames: camera frame, mm.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

_jit = numba.njit(cache=True, nogil=True)


@_jit
def _adj_mul(s00: float, s01: float, s02: float, s11: float, s12: float, s22: float,
             v0: float, v1: float, v2: float) -> tuple[float, float, float]:
    """adj(S)·v for a symmetric 3×3 S (S·adj(S) = det(S)·I): S⁻¹v up to scale."""
    a00 = s11 * s22 - s12 * s12
    a11 = s00 * s22 - s02 * s02
    a22 = s00 * s11 - s01 * s01
    a01 = s02 * s12 - s01 * s22
    a02 = s01 * s12 - s02 * s11
    a12 = s01 * s02 - s00 * s12
    return (a00 * v0 + a01 * v1 + a02 * v2, a01 * v0 + a11 * v1 + a12 * v2,
            a02 * v0 + a12 * v1 + a22 * v2)


@_jit
def _unit(v0: float, v1: float, v2: float) -> tuple[float, float, float]:
    norm = np.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    if norm == 0.0:
        return 0.0, 0.0, 0.0
    return v0 / norm, v1 / norm, v2 / norm


@_jit
def _fit(P: NDArray, Q: NDArray, lo: int, hi: int, r0: float, r1: float, r2: float,
         reach2: float, inv2s2: float, n0: float, n1: float, n2: float, cn: float,
         limit: float, out: NDArray) -> int:
    """Weighted moments of the points within ``reach2`` of ray r (and, if limit > 0,
    within ``limit`` of the plane n·q = cn): out = [Σw, cx, cy, cz, S00, S01, S02, S11,
    S12, S22] (centroid and covariance, of Q). Returns the number of points used."""
    sw = sx = sy = sz = sxx = sxy = sxz = syy = syz = szz = 0.0
    count = 0
    for i in range(lo, hi):
        px, py, pz = P[i, 0], P[i, 1], P[i, 2]
        t = px * r0 + py * r1 + pz * r2
        d2 = px * px + py * py + pz * pz - t * t
        if d2 > reach2:
            continue
        qx, qy, qz = Q[i, 0], Q[i, 1], Q[i, 2]
        if limit > 0.0 and abs(qx * n0 + qy * n1 + qz * n2 - cn) > limit:
            continue
        w = np.exp(-d2 * inv2s2)
        sw += w
        sx += w * qx
        sy += w * qy
        sz += w * qz
        sxx += w * qx * qx
        sxy += w * qx * qy
        sxz += w * qx * qz
        syy += w * qy * qy
        syz += w * qy * qz
        szz += w * qz * qz
        count += 1
    out[0] = sw
    if sw <= 0.0:
        return count
    cx, cy, cz = sx / sw, sy / sw, sz / sw
    out[1], out[2], out[3] = cx, cy, cz
    out[4] = sxx / sw - cx * cx
    out[5] = sxy / sw - cx * cy
    out[6] = sxz / sw - cx * cz
    out[7] = syy / sw - cy * cy
    out[8] = syz / sw - cy * cz
    out[9] = szz / sw - cz * cz
    return count


@_jit
def plane_fits(P: NDArray, Q: NDArray, lo: NDArray, hi: NDArray, unit: NDArray,
               reach: float, sigma: float, robust_iterations: int, min_outlier: float
               ) -> tuple[NDArray, NDArray, NDArray, NDArray, NDArray, NDArray]:
    """One Gaussian-weighted plane per ray (the paper's Eqs. 6-14), robustly refitted.

    ``P`` N×3 points (camera frame, mm) and ``Q`` the same relative to a point near them
    (for conditioning); ray j (``unit`` M×3) considers the points ``lo[j]:hi[j]``, of
    those the ones within ``reach`` mm of the ray, weighted exp(−d²/2σ²). The normal is
    the covariance's eigenvector of the smallest eigenvalue λ₀, by inverse iteration
    (S⁻¹n ∝ adj(S)·n) from the reversed ray — a visible surface's normal is never
    perpendicular to it, and each step shrinks the error by λ₀/λ₁, the plane residual²
    over the spread² (~1e-4 here), so two steps are exact to rounding. λ₁ is the smaller
    root of t² − (tr S − λ₀)·t + λ₁λ₂, with λ₁λ₂ = tr adj(S) − λ₀(tr S − λ₀). Each refit
    drops the points farther than max(3√λ₀, ``min_outlier``) from the plane (stripe ends
    biased by the gap, specks) and takes one more step from the previous normal.

    Returns centroids (M×3, in Q's frame), normals (M×3 unit, toward the camera side of
    the ray), λ₀ and λ₁ of the first fit's spread (M, mm²; λ₀ of the last fit), weight
    sums (M) and point counts within reach (M).
    """
    m = unit.shape[0]
    C = np.full((m, 3), np.nan)
    N = np.full((m, 3), np.nan)
    var0 = np.full(m, np.nan)
    var1 = np.full(m, np.nan)
    wsum = np.zeros(m)
    counts = np.zeros(m, np.int64)
    mom = np.empty(10)
    reach2 = reach * reach
    inv2s2 = 0.5 / (sigma * sigma)
    for j in range(m):
        r0, r1, r2 = unit[j, 0], unit[j, 1], unit[j, 2]
        counts[j] = _fit(P, Q, lo[j], hi[j], r0, r1, r2, reach2, inv2s2, 0.0, 0.0, 0.0,
                         0.0, 0.0, mom)
        if counts[j] < 3 or mom[0] <= 0.0:
            continue
        n0, n1, n2 = -r0, -r1, -r2
        lam0 = 0.0
        for it in range(robust_iterations + 1):
            if it > 0:
                limit = max(3.0 * np.sqrt(max(lam0, 0.0)), min_outlier)
                cn = mom[1] * n0 + mom[2] * n1 + mom[3] * n2
                _fit(P, Q, lo[j], hi[j], r0, r1, r2, reach2, inv2s2, n0, n1, n2, cn,
                     limit, mom)
                if mom[0] <= 0.0:
                    break
            s00, s01, s02, s11, s12, s22 = mom[4], mom[5], mom[6], mom[7], mom[8], mom[9]
            for _ in range(2 if it == 0 else 1):
                v0, v1, v2 = _adj_mul(s00, s01, s02, s11, s12, s22, n0, n1, n2)
                n0, n1, n2 = _unit(v0, v1, v2)
            lam0 = (n0 * (s00 * n0 + s01 * n1 + s02 * n2) + n1 * (s01 * n0 + s11 * n1
                    + s12 * n2) + n2 * (s02 * n0 + s12 * n1 + s22 * n2))
            if it == 0:
                s = s00 + s11 + s22 - lam0
                q = (s11 * s22 - s12 * s12 + s00 * s22 - s02 * s02 + s00 * s11
                     - s01 * s01 - lam0 * s)
                disc = np.sqrt(max(s * s - 4.0 * q, 0.0))
                var1[j] = 2.0 * q / (s + disc) if s + disc > 0.0 else 0.0
        if mom[0] <= 0.0:
            continue
        if n0 * r0 + n1 * r1 + n2 * r2 > 0.0:  # toward the camera
            n0, n1, n2 = -n0, -n1, -n2
        C[j, 0], C[j, 1], C[j, 2] = mom[1], mom[2], mom[3]
        N[j, 0], N[j, 1], N[j, 2] = n0, n1, n2
        var0[j] = lam0
        wsum[j] = mom[0]
    return C, N, var0, var1, wsum, counts


@_jit
def normal_field(C: NDArray, N: NDArray, X: NDArray, weight: NDArray, radius: float,
                 ridge: float, min_fits: int) -> NDArray:
    """Normals at the points ``X`` (M×3) from a linear normal field n(c) ≈ a + B(c − X_j)
    fitted, for each j, to the plane fits (centroids C, normals N, M×3; weights M)
    within ``radius`` mm of X_j: weighted least squares with ridge ``ridge`` (mm²) on B.
    In centred form a = n̄ − Bd̄ with Bᵀ = (Σdd + ridge·I)⁻¹Σdn, d = c − X_j. Points with
    fewer than ``min_fits`` fits near them keep their own normal."""
    m = C.shape[0]
    out = N.copy()
    r2 = radius * radius
    for j in range(m):
        k0 = 0.0
        d = np.zeros(3)
        nb = np.zeros(3)
        dd = np.zeros((3, 3))
        dn = np.zeros((3, 3))
        count = 0
        for i in range(m):
            e0, e1, e2 = C[i, 0] - X[j, 0], C[i, 1] - X[j, 1], C[i, 2] - X[j, 2]
            if e0 * e0 + e1 * e1 + e2 * e2 > r2:
                continue
            w = weight[i]
            count += 1
            k0 += w
            e = (e0, e1, e2)
            for a in range(3):
                d[a] += w * e[a]
                nb[a] += w * N[i, a]
                for b in range(3):
                    dd[a, b] += w * e[a] * e[b]
                    dn[a, b] += w * e[a] * N[i, b]
        if count < min_fits or k0 <= 0.0:
            continue
        d /= k0
        nb /= k0
        for a in range(3):
            for b in range(3):
                dd[a, b] = dd[a, b] / k0 - d[a] * d[b]
                dn[a, b] = dn[a, b] / k0 - d[a] * nb[b]
            dd[a, a] += ridge
        # Bᵀ = dd⁻¹·dn by cofactors; then a = n̄ − d̄ᵀBᵀ
        det = (dd[0, 0] * (dd[1, 1] * dd[2, 2] - dd[1, 2] * dd[1, 2])
               - dd[0, 1] * (dd[0, 1] * dd[2, 2] - dd[1, 2] * dd[0, 2])
               + dd[0, 2] * (dd[0, 1] * dd[1, 2] - dd[1, 1] * dd[0, 2]))
        if det <= 0.0:
            continue
        a0, a1, a2 = nb[0], nb[1], nb[2]
        for b in range(3):
            v0, v1, v2 = _adj_mul(dd[0, 0], dd[0, 1], dd[0, 2], dd[1, 1], dd[1, 2],
                                  dd[2, 2], dn[0, b], dn[1, b], dn[2, b])
            bt = (d[0] * v0 + d[1] * v1 + d[2] * v2) / det  # (d̄ᵀBᵀ)_b
            if b == 0:
                a0 -= bt
            elif b == 1:
                a1 -= bt
            else:
                a2 -= bt
        a0, a1, a2 = _unit(a0, a1, a2)
        if a0 * N[j, 0] + a1 * N[j, 1] + a2 * N[j, 2] < 0.0:
            a0, a1, a2 = -a0, -a1, -a2
        out[j, 0], out[j, 1], out[j, 2] = a0, a1, a2
    return out


@_jit
def stepped_fits(PA: NDArray, QA: NDArray, loA: NDArray, hiA: NDArray, PB: NDArray,
                 QB: NDArray, loB: NDArray, hiB: NDArray, unit: NDArray, reach: float,
                 sigma: float) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """Two parallel planes per ray, one per plate of a high-low step: the points of side
    A (``PA``/``QA``, ray j considering ``loA[j]:hiA[j]``) and of side B, Gaussian-
    weighted as in :func:`plane_fits`, share one normal — the smallest eigenvector of
    the pooled within-side covariance (each side about its own centroid, weighted by its
    weight sum) — and each side keeps its own offset. Returns the normals (M×3, toward
    the camera), the two centroids (M×3 each, in Q's frame) and the pooled λ₀ (M, mm²);
    NaN where a side has no weight."""
    m = unit.shape[0]
    N = np.full((m, 3), np.nan)
    CA = np.full((m, 3), np.nan)
    CB = np.full((m, 3), np.nan)
    var0 = np.full(m, np.nan)
    ma = np.empty(10)
    mb = np.empty(10)
    reach2 = reach * reach
    inv2s2 = 0.5 / (sigma * sigma)
    for j in range(m):
        r0, r1, r2 = unit[j, 0], unit[j, 1], unit[j, 2]
        ka = _fit(PA, QA, loA[j], hiA[j], r0, r1, r2, reach2, inv2s2, 0.0, 0.0, 0.0, 0.0,
                  0.0, ma)
        kb = _fit(PB, QB, loB[j], hiB[j], r0, r1, r2, reach2, inv2s2, 0.0, 0.0, 0.0, 0.0,
                  0.0, mb)
        if ka < 3 or kb < 3 or ma[0] <= 0.0 or mb[0] <= 0.0:
            continue
        fa = ma[0] / (ma[0] + mb[0])
        fb = 1.0 - fa
        s00 = fa * ma[4] + fb * mb[4]
        s01 = fa * ma[5] + fb * mb[5]
        s02 = fa * ma[6] + fb * mb[6]
        s11 = fa * ma[7] + fb * mb[7]
        s12 = fa * ma[8] + fb * mb[8]
        s22 = fa * ma[9] + fb * mb[9]
        n0, n1, n2 = -r0, -r1, -r2
        for _ in range(3):
            v0, v1, v2 = _adj_mul(s00, s01, s02, s11, s12, s22, n0, n1, n2)
            n0, n1, n2 = _unit(v0, v1, v2)
        if n0 * r0 + n1 * r1 + n2 * r2 > 0.0:
            n0, n1, n2 = -n0, -n1, -n2
        N[j, 0], N[j, 1], N[j, 2] = n0, n1, n2
        CA[j, 0], CA[j, 1], CA[j, 2] = ma[1], ma[2], ma[3]
        CB[j, 0], CB[j, 1], CB[j, 2] = mb[1], mb[2], mb[3]
        var0[j] = (n0 * (s00 * n0 + s01 * n1 + s02 * n2) + n1 * (s01 * n0 + s11 * n1
                   + s12 * n2) + n2 * (s02 * n0 + s12 * n1 + s22 * n2))
    return N, CA, CB, var0
