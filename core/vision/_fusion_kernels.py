"""Compiled kernels of the fusion: Gaussian-weighted plane fits per ray, the normal
field, the robust depth surface that drops gross outliers, and the stages around them —
the laser points near the groove, the fits at the groove's rays (one plane, or one per
plate across a high-low step), the rays met with them. Private to
:mod:`core.vision.fusion`, which documents the method.

Numba loops, because the work is a few dozen small fits per frame: as numpy array
expressions it is dominated by the per-call overhead of ~150 array operations (1 ms),
here it is the arithmetic — one pass over the points near each ray. Every stage
computes what the numpy expression it replaced did (``np.interp``, ``np.searchsorted``,
``np.gradient``: the same formulas). One file: numba's cache is invalidated by changes
to a function's own file only, so kernels that call each other live together.
Frames: camera frame, mm; rays with z = 1 unless called unit.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

_jit = numba.njit(cache=True, nogil=True, error_model="numpy")  # x/0: inf or NaN, as numpy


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
         limit: float, out: NDArray, wbuf: NDArray, reuse: bool) -> int:
    """Weighted moments of the points within ``reach2`` of ray r (and, if limit > 0,
    within ``limit`` of the plane n·q = cn): out = [Σw, cx, cy, cz, S00, S01, S02, S11,
    S12, S22] (centroid and covariance, of Q). Returns the number of points used. Each
    point's weight goes into ``wbuf[i − lo]`` (−1 beyond reach); with ``reuse`` they are
    read from there (a refit of the same ray: the same weights, no exp again)."""
    sw = sx = sy = sz = sxx = sxy = sxz = syy = syz = szz = 0.0
    count = 0
    for i in range(lo, hi):
        if reuse:
            w = wbuf[i - lo]
            if w < 0.0:
                continue
        else:
            px, py, pz = P[i, 0], P[i, 1], P[i, 2]
            t = px * r0 + py * r1 + pz * r2
            d2 = px * px + py * py + pz * pz - t * t
            if d2 > reach2:
                wbuf[i - lo] = -1.0
                continue
            w = np.exp(-d2 * inv2s2)
            wbuf[i - lo] = w
        qx, qy, qz = Q[i, 0], Q[i, 1], Q[i, 2]
        if limit > 0.0 and abs(qx * n0 + qy * n1 + qz * n2 - cn) > limit:
            continue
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
def _window_buffer(lo: NDArray, hi: NDArray) -> NDArray:
    """Room for the weights of the longest point window ``lo[j]:hi[j]``."""
    longest = 1
    for j in range(lo.size):
        longest = max(longest, hi[j] - lo[j])
    return np.empty(longest)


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
    wbuf = _window_buffer(lo, hi)
    reach2 = reach * reach
    inv2s2 = 0.5 / (sigma * sigma)
    for j in range(m):
        r0, r1, r2 = unit[j, 0], unit[j, 1], unit[j, 2]
        counts[j] = _fit(P, Q, lo[j], hi[j], r0, r1, r2, reach2, inv2s2, 0.0, 0.0, 0.0,
                         0.0, 0.0, mom, wbuf, False)
        if counts[j] < 3 or mom[0] <= 0.0:
            continue
        n0, n1, n2 = -r0, -r1, -r2
        lam0 = 0.0
        for it in range(robust_iterations + 1):
            if it > 0:
                limit = max(3.0 * np.sqrt(max(lam0, 0.0)), min_outlier)
                cn = mom[1] * n0 + mom[2] * n1 + mom[3] * n2
                _fit(P, Q, lo[j], hi[j], r0, r1, r2, reach2, inv2s2, n0, n1, n2, cn,
                     limit, mom, wbuf, True)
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
    d = np.zeros(3)  # (reset per point: no allocation in the loop)
    nb = np.zeros(3)
    dd = np.zeros((3, 3))
    dn = np.zeros((3, 3))
    for j in range(m):
        k0 = 0.0
        d[:] = 0.0
        nb[:] = 0.0
        dd[:] = 0.0
        dn[:] = 0.0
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
    wa = _window_buffer(loA, hiA)
    wb = _window_buffer(loB, hiB)
    reach2 = reach * reach
    inv2s2 = 0.5 / (sigma * sigma)
    for j in range(m):
        r0, r1, r2 = unit[j, 0], unit[j, 1], unit[j, 2]
        ka = _fit(PA, QA, loA[j], hiA[j], r0, r1, r2, reach2, inv2s2, 0.0, 0.0, 0.0, 0.0,
                  0.0, ma, wa, False)
        kb = _fit(PB, QB, loB[j], hiB[j], r0, r1, r2, reach2, inv2s2, 0.0, 0.0, 0.0, 0.0,
                  0.0, mb, wb, False)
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


@_jit
def _depth_basis(P: NDArray) -> NDArray:
    """N×6 quadratic basis over the normalized image coordinates (x/z, y/z) of the
    points, centred and scaled on all of them (a strip of points along the groove makes
    the raw monomials nearly collinear: the normal equations of the centred ones are
    well conditioned)."""
    n = P.shape[0]
    u = P[:, 0] / P[:, 2]
    v = P[:, 1] / P[:, 2]
    mu, mv = u.mean(), v.mean()
    su = np.sqrt(((u - mu) ** 2).mean()) or 1.0
    sv = np.sqrt(((v - mv) ** 2).mean()) or 1.0
    A = np.empty((n, 6))
    for i in range(n):
        x = (u[i] - mu) / su
        y = (v[i] - mv) / sv
        A[i, 0], A[i, 1], A[i, 2], A[i, 3], A[i, 4], A[i, 5] = 1.0, x, y, x * x, x * y, y * y
    return A


@_jit
def _quadratic_depth(A: NDArray, z: NDArray, keep: NDArray, dev: NDArray) -> bool:
    """Least squares z ≈ A·coef over the ``keep`` points (normal equations, Cholesky);
    ``dev`` ← |A·coef − z| at every point. False if singular."""
    n = z.size
    ata = np.zeros((6, 6))
    atz = np.zeros(6)
    for i in range(n):
        if not keep[i]:
            continue
        for r in range(6):
            atz[r] += A[i, r] * z[i]
            for c in range(r, 6):
                ata[r, c] += A[i, r] * A[i, c]
    L = np.zeros((6, 6))
    for r in range(6):
        for c in range(r + 1):
            s = ata[c, r]
            for k in range(c):
                s -= L[r, k] * L[c, k]
            if r == c:
                if s <= 1e-12 * ata[r, r] or s <= 0.0:
                    return False
                L[r, r] = np.sqrt(s)
            else:
                L[r, c] = s / L[c, c]
    y6 = np.empty(6)
    for r in range(6):
        s = atz[r]
        for k in range(r):
            s -= L[r, k] * y6[k]
        y6[r] = s / L[r, r]
    coef = np.empty(6)
    for r in range(5, -1, -1):
        s = y6[r]
        for k in range(r + 1, 6):
            s -= L[k, r] * coef[k]
        coef[r] = s / L[r, r]
    for i in range(n):
        f = 0.0
        for r in range(6):
            f += A[i, r] * coef[r]
        dev[i] = abs(f - z[i])
    return True


@_jit
def _kept_median(dev: NDArray, keep: NDArray) -> float:
    buf = np.empty(dev.size)
    m = 0
    for i in range(dev.size):
        if keep[i]:
            buf[m] = dev[i]
            m += 1
    return np.median(buf[:m])


@_jit
def depth_inliers(P: NDArray, limit: float, rounds: int) -> NDArray:
    """Mask of the points (N×3, camera frame, mm) within ``limit`` mm of a depth surface
    z = quadratic(x/z, y/z) fitted robustly: from the median depth, each of ``rounds``
    rounds refits to the points within max(3 × the kept points' median deviation,
    ``limit``) of the last fit (stops with fewer than 6 kept, or when the kept points
    no longer change: the next fit would be the same)."""
    n = P.shape[0]
    z = P[:, 2].copy()
    dev = np.abs(z - np.median(z))
    keep = dev <= max(3.0 * np.median(dev), limit)
    A = _depth_basis(P)
    for _ in range(rounds):
        if np.count_nonzero(keep) < 6:
            break
        if not _quadratic_depth(A, z, keep, dev):
            break
        new = dev <= max(3.0 * _kept_median(dev, keep), limit)
        if np.array_equal(new, keep):
            break
        keep = new
    out = np.empty(n, np.bool_)
    for i in range(n):
        out[i] = dev[i] <= limit
    return out


@_jit
def _segment(x: float, xp: NDArray, guess: int) -> int:
    """The last j with xp[j] <= x (xp increasing, xp[0] <= x <= xp[-1]), tried first at
    ``guess`` and its neighbour (consecutive laser points lie close along a stripe, as
    numpy's interp guesses too), else by bisection."""
    n = xp.size
    if 0 <= guess < n - 1 and xp[guess] <= x:
        if x < xp[guess + 1]:
            return guess
        if guess + 2 < n and x < xp[guess + 2]:
            return guess + 1
    elif 0 < guess < n and xp[guess - 1] <= x < xp[guess]:
        return guess - 1
    lo, hi = 0, n
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if xp[mid] <= x:
            lo = mid
        else:
            hi = mid
    return lo


@_jit
def _interp(x: float, xp: NDArray, fp: NDArray, slopes: NDArray, left: float,
            right: float, j: int) -> float:
    """``np.interp(x, xp, fp, left, right)`` for one x in segment ``j`` (:func:`_segment`;
    xp increasing; ``slopes`` the segments' (fp[j+1] − fp[j]) / (xp[j+1] − xp[j]), as
    numpy precomputes them)."""
    n = xp.size
    if x != x:
        return x
    if x > xp[n - 1]:
        return right
    if x < xp[0]:
        return left
    if j == n - 1 or xp[j] == x:
        return fp[j]
    return slopes[j] * (x - xp[j]) + fp[j]


@_jit
def _slopes(xp: NDArray, fp: NDArray) -> NDArray:
    out = np.empty(max(xp.size - 1, 0))
    for j in range(out.size):
        out[j] = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    return out


@_jit
def _bisect(a: NDArray, v: float, right: bool) -> int:
    """``np.searchsorted(a, v, side)`` for one value."""
    lo, hi = 0, a.size
    while lo < hi:
        mid = (lo + hi) >> 1
        if a[mid] < v or (right and a[mid] == v):
            lo = mid + 1
        else:
            hi = mid
    return lo


@_jit
def gap_end_pixels(px: NDArray, width: NDArray, pick: NDArray) -> NDArray:
    """The picked groove pixels (K of ``px`` N×2) and the two pixels half a gap width
    (``width`` N, px; NaN: the pixel itself) to either side of each, across the groove:
    3K×2, the K picked pixels, then the K ends on one side, then on the other."""
    k = pick.size
    last = px.shape[0] - 1
    out = np.empty((3 * k, 2))
    for i in range(k):
        j = pick[i]
        if last:
            a, b = min(j + 1, last), max(j - 1, 0)
            t0, t1 = px[a, 0] - px[b, 0], px[a, 1] - px[b, 1]
        else:
            t0, t1 = 1.0, 0.0
        w = width[j]
        scale = (0.5 * w if np.isfinite(w) else 0.0) / max(np.hypot(t0, t1), 1e-9)
        h0, h1 = -t1 * scale, t0 * scale
        out[i, 0], out[i, 1] = px[j, 0], px[j, 1]
        out[k + i, 0], out[k + i, 1] = px[j, 0] - h0, px[j, 1] - h1
        out[2 * k + i, 0], out[2 * k + i, 1] = px[j, 0] + h0, px[j, 1] + h1
    return out


@_jit
def near_groove(P: NDArray, gx: NDArray, gy: NDArray, clearance: float, reach: float,
                gross_outlier: float, min_points: int
                ) -> tuple[NDArray, NDArray, NDArray, int]:
    """The laser points (``P`` N×3) clear of the groove (``gx``, ``gy``: its rays in
    normalized coordinates, increasing x) by more than ``clearance`` and within 1.2 ×
    ``reach`` mm of it across, in front of the camera; sorted by normalized x; then,
    from 15 points on, those within ``gross_outlier`` mm of the robust depth surface
    (:func:`depth_inliers`). Returns their P, normalized x, signed
    distance across the groove (normalized, foreshortened by the groove's slope) and the
    number near the groove before the gross outliers went (the count without them is
    the arrays' length)."""
    n, k = P.shape[0], gx.size
    mid = np.empty(max(k - 1, 0))
    dslope = np.empty(max(k - 1, 0))
    for j in range(k - 1):
        mid[j] = 0.5 * (gx[j + 1] + gx[j])
        dslope[j] = (gy[j + 1] - gy[j]) / (gx[j + 1] - gx[j])
    s_mid = _slopes(mid, dslope)
    s_g = _slopes(gx, gy)
    xs = np.empty(n)
    sg = np.empty(n)
    keep = np.zeros(n, np.bool_)
    m = 0
    jm = jg = 0  # the segments of the last point (the guesses for the next)
    for i in range(n):
        z = P[i, 2]
        if not z > 0:
            continue  # behind the camera (or not a number)
        x, y = P[i, 0] / z, P[i, 1] / z
        if k > 1:
            if mid[0] <= x <= mid[-1]:
                jm = _segment(x, mid, jm)
            slope = _interp(x, mid, dslope, s_mid, dslope[0], dslope[-1], jm)
            if gx[0] <= x <= gx[-1]:
                jg = _segment(x, gx, jg)
            g = _interp(x, gx, gy, s_g, np.nan, np.nan, jg)
        else:
            slope = 0.0
            g = gy[0] if x == gx[0] else np.nan
        signed = (y - g) / np.sqrt(1.0 + slope * slope)
        across = abs(signed)
        if across > clearance and across * z <= 1.2 * reach:
            keep[i] = True
            xs[i] = x
            sg[i] = signed
            m += 1
    idx = np.flatnonzero(keep)
    order = idx[np.argsort(xs[idx])]
    Pn = np.empty((m, 3))
    xn = np.empty(m)
    sn = np.empty(m)
    for r in range(m):
        i = order[r]
        Pn[r, 0], Pn[r, 1], Pn[r, 2] = P[i, 0], P[i, 1], P[i, 2]
        xn[r] = xs[i]
        sn[r] = sg[i]
    if m < min_points or m < 15:
        return Pn, xn, sn, m
    sane = depth_inliers(Pn, gross_outlier, 4)
    sel = np.flatnonzero(sane)
    return Pn[sel], xn[sel], sn[sel], m


@_jit
def _ranges(x: NDArray, gx: NDArray, reach_x: float) -> tuple[NDArray, NDArray]:
    lo = np.empty(gx.size, np.int64)
    hi = np.empty(gx.size, np.int64)
    for j in range(gx.size):
        lo[j] = _bisect(x, gx[j] - reach_x, False)
        hi[j] = _bisect(x, gx[j] + reach_x, True)
    return lo, hi


@_jit
def supported(x: NDArray, gx: NDArray, reach_x: float, min_points: int, two_sided: bool
              ) -> tuple[NDArray, NDArray, NDArray]:
    """The rays (normalized x ``gx`` K) with at least ``min_points`` points (sorted
    normalized x ``x``) within ``reach_x`` along the groove — and, if ``two_sided``, 3
    on either side of the ray: (their indices, and for them the first and past-the-last
    point within reach)."""
    lo, hi = _ranges(x, gx, reach_x)
    ok = np.empty(gx.size, np.bool_)
    for j in range(gx.size):
        ok[j] = hi[j] - lo[j] >= min_points
        if two_sided and ok[j]:
            mid = _bisect(x, gx[j], False)
            ok[j] = mid - lo[j] >= 3 and hi[j] - mid >= 3
    index = np.flatnonzero(ok)
    return index, lo[index], hi[index]


@_jit
def _dot(a: NDArray, i: int, b: NDArray, j: int) -> float:
    return a[i, 0] * b[j, 0] + a[i, 1] * b[j, 1] + a[i, 2] * b[j, 2]


@_jit
def _side_fits(P: NDArray, x: NDArray, side: NDArray, origin: NDArray, gx: NDArray,
               reach_x: float, unit: NDArray, reach: float, sigma: float, robust: int,
               min_outlier: float, half: int, min_var1: float, min_weight: float
               ) -> tuple[NDArray, NDArray, NDArray, NDArray, NDArray, NDArray, NDArray,
                          NDArray]:
    """One plate's points (mask ``side``) and its plane per ray: (P, P − origin, lo, hi,
    centroids (camera frame), normals, λ₀, a usable fit)."""
    sel = np.flatnonzero(side)
    Ps = P[sel]
    Qs = Ps - origin
    lo, hi = _ranges(x[sel], gx, reach_x)
    cs, ns, vs, v1s, ws, ks = plane_fits(Ps, Qs, lo, hi, unit, reach, sigma, robust,
                                         min_outlier)
    ok = np.empty(gx.size, np.bool_)
    for j in range(gx.size):
        ok[j] = ks[j] >= half and v1s[j] >= min_var1 and ws[j] >= min_weight
        cs[j, 0] += origin[0]
        cs[j, 1] += origin[1]
        cs[j, 2] += origin[2]
    return Ps, Qs, lo, hi, cs, ns, vs, ok


@_jit
def _meet(rays: NDArray, n: NDArray, c: NDArray, j: int, out: NDArray) -> None:
    """out ← ray j met with the plane through c[j] of normal n[j]."""
    s = _dot(n, j, c, j) / _dot(n, j, rays, j)
    out[0], out[1], out[2] = rays[j, 0] * s, rays[j, 1] * s, rays[j, 2] * s


@_jit
def two_plates(P: NDArray, x: NDArray, signed: NDArray, origin: NDArray, gx: NDArray,
               reach_x: float, unit: NDArray, reach: float, sigma: float, robust: int,
               min_outlier: float, min_points: int, min_spread: float,
               step_side_weight: float, step_threshold: float, two_sided_only: bool,
               c: NDArray, n: NDArray, good: NDArray, var: NDArray, rays: NDArray
               ) -> tuple[NDArray, NDArray, NDArray, NDArray, NDArray, NDArray]:
    """Each plate's plane fitted on its own side of the gap, and the step between them
    at each ray (signed along their mean normal). When the frame's median step exceeds
    the threshold, the plates are misaligned: where both sides have support the
    mid-plane replaces the joint fit (point between the two planes, normal their mean);
    where only one side has, that plate's plane moved by half the frame's step toward
    the other. ``P``/``x``/``signed`` sorted by x. Returns (points' planes' centroids,
    normals, good, the signed step mm (the plate beside the groove's larger image y less
    the other, along their mean normal; NaN without support on both sides), residual
    variance, mask of the pixels placed by this rule); ``c``, ``n``, ``good``, ``var``
    unchanged when the plates are level."""
    k = gx.size
    half = max(min_points // 2, 6)
    min_var1 = (0.5 * min_spread) ** 2
    PA, QA, loA, hiA, ca, na, va, oka = _side_fits(
        P, x, signed < 0, origin, gx, reach_x, unit, reach, sigma, robust, min_outlier,
        half, min_var1, step_side_weight)
    PB, QB, loB, hiB, cb, nb, vb, okb = _side_fits(
        P, x, signed > 0, origin, gx, reach_x, unit, reach, sigma, robust, min_outlier,
        half, min_var1, step_side_weight)
    n2, c2a, c2b, v2 = stepped_fits(PA, QA, loA, hiA, PB, QB, loB, hiB, unit, reach, sigma)
    both = oka & okb
    step = np.full(k, np.nan)
    nm = np.empty((k, 3))
    xa = np.empty(3)
    xb = np.empty(3)
    n_both = 0
    for j in range(k):
        if both[j] and np.isfinite(n2[j, 0]):  # pooled: parallel plates
            for a in range(3):
                na[j, a] = n2[j, a]
                nb[j, a] = n2[j, a]
                ca[j, a] = c2a[j, a] + origin[a]
                cb[j, a] = c2b[j, a] + origin[a]
            va[j] = v2[j]
            vb[j] = v2[j]
        _meet(rays, na, ca, j, xa)
        _meet(rays, nb, cb, j, xb)
        m0, m1, m2 = na[j, 0] + nb[j, 0], na[j, 1] + nb[j, 1], na[j, 2] + nb[j, 2]
        norm = np.sqrt(m0 * m0 + m1 * m1 + m2 * m2)
        nm[j, 0], nm[j, 1], nm[j, 2] = m0 / norm, m1 / norm, m2 / norm
        if both[j]:
            step[j] = (nm[j, 0] * (xb[0] - xa[0]) + nm[j, 1] * (xb[1] - xa[1])
                       + nm[j, 2] * (xb[2] - xa[2]))
            n_both += 1
    none = np.zeros(k, np.bool_)
    if n_both < 2:
        return c, n, good, step, var, none
    frame_step = np.median(step[both])
    if abs(frame_step) <= step_threshold:
        return c, n, good, step, var, none
    c, n, var = c.copy(), n.copy(), var.copy()
    placed = np.zeros(k, np.bool_)
    for j in range(k):
        if both[j]:  # points on the mid-plane (parallel plates: the centroids' midpoint)
            for a in range(3):
                c[j, a] = 0.5 * (ca[j, a] + cb[j, a])
                n[j, a] = nm[j, a]
            var[j] = 0.5 * (va[j] + vb[j])
        elif oka[j]:
            for a in range(3):
                c[j, a] = ca[j, a] + 0.5 * frame_step * na[j, a]
                n[j, a] = na[j, a]
            var[j] = va[j]
        elif okb[j]:
            for a in range(3):
                c[j, a] = cb[j, a] - 0.5 * frame_step * nb[j, a]
                n[j, a] = nb[j, a]
            var[j] = vb[j]
        placed[j] = both[j] if two_sided_only else (oka[j] or okb[j])
        # a point is only as good as its support is centred (off the ray by ≤ σ)
        r0, r1, r2 = rays[j, 0], rays[j, 1], rays[j, 2]
        rn = np.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
        r0, r1, r2 = r0 / rn, r1 / rn, r2 / rn
        t = c[j, 0] * r0 + c[j, 1] * r1 + c[j, 2] * r2
        e0, e1, e2 = c[j, 0] - t * r0, c[j, 1] - t * r1, c[j, 2] - t * r2
        placed[j] = placed[j] and np.sqrt(e0 * e0 + e1 * e1 + e2 * e2) <= sigma
        if not both[j] and (oka[j] or okb[j]):
            step[j] = frame_step
    return c, n, placed, step, var, placed


@_jit
def off_ray(c: NDArray, unit: NDArray) -> NDArray:
    """Distance (mm) of each centroid (K×3) from its ray (unit K×3)."""
    out = np.empty(c.shape[0])
    for j in range(c.shape[0]):
        t = _dot(c, j, unit, j)
        e0, e1, e2 = c[j, 0] - t * unit[j, 0], c[j, 1] - t * unit[j, 1], c[j, 2] - t * unit[j, 2]
        out[j] = np.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
    return out


@_jit
def gap_widths(width_px: NDArray, e0: NDArray, e1: NDArray, X: NDArray, normals: NDArray,
               step_signed: NDArray) -> NDArray:
    """Gap width (mm) per point: the rays ``e0``, ``e1`` (K×3, camera frame, z = 1)
    through the two ends of the groove's width (``width_px`` K; NaN: not measured, no
    width), each met with the surface of its own plate — the local plane through the
    fused point X (K×3 mm, normal K×3, in groove order) moved by half the signed step
    (``step_signed`` K mm, 0: level plates) toward that plate —, and their distance
    across the seam (within the plates' plane, perpendicular to the seam's direction
    through the X: a ray off the image centre meets the two plates' heights at points
    apart along the seam too). The plate beside the groove's larger image y is the one
    the step is signed toward (:func:`two_plates`)."""
    m = X.shape[0]
    out = np.full(m, np.nan)
    d = np.empty(3)
    t = np.empty(3)
    for i in range(m):
        kk = _dot(normals, i, X, i)
        half = 0.5 * step_signed[i]
        low = e0[i, 1] / e0[i, 2] < e1[i, 1] / e1[i, 2]  # e0 on the smaller-y plate
        k0 = kk - half if low else kk + half
        k1 = kk + half if low else kk - half
        s0 = k0 / _dot(e0, i, normals, i)
        s1 = k1 / _dot(e1, i, normals, i)
        for a in range(3):
            d[a] = e1[i, a] * s1 - e0[i, a] * s0
        dn = d[0] * normals[i, 0] + d[1] * normals[i, 1] + d[2] * normals[i, 2]
        for a in range(3):
            d[a] -= dn * normals[i, a]
        if m >= 2:  # across the seam: the two edges' distance, not along them
            a_, b_ = min(i + 1, m - 1), max(i - 1, 0)
            div = 2.0 if 0 < i < m - 1 else 1.0  # (np.gradient: one-sided at the ends)
            for a in range(3):
                t[a] = (X[a_, a] - X[b_, a]) / div
            tn = t[0] * normals[i, 0] + t[1] * normals[i, 1] + t[2] * normals[i, 2]
            for a in range(3):
                t[a] -= tn * normals[i, a]
            norm = np.sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2])
            for a in range(3):
                t[a] = t[a] / max(norm, 1e-12) if norm > 1e-9 else 0.0
            dt = d[0] * t[0] + d[1] * t[1] + d[2] * t[2]
            for a in range(3):
                d[a] -= dt * t[a]
        if np.isfinite(width_px[i]):
            out[i] = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    return out


@_jit
def ray_points(c: NDArray, n: NDArray, rays: NDArray, wsum: NDArray, stepped: NDArray,
               off: NDArray, field_mm: float, refit_with_field: bool, edge_offset: float
               ) -> tuple[NDArray, NDArray]:
    """Each fit's ray met with its plane (K fits: centroids, normals, rays z = 1, weight
    sums, stepped, centroid's offset from the ray): the points and normals (K×3). With
    ``field_mm`` > 0 the normals are the smoothed field's and the rays of stepped fits
    (all if ``refit_with_field``) meet the plane of that normal; an outermost point whose
    support is off its ray by more than ``edge_offset`` takes its inner neighbour's."""
    k = c.shape[0]
    X = np.empty((k, 3))
    for j in range(k):
        _meet(rays, n, c, j, X[j])
    normals = n.copy()
    if field_mm > 0:
        normals = normal_field(c, n, X, wsum, field_mm, 0.05, 6)
        for j in range(k):
            if stepped[j] or refit_with_field:
                _meet(rays, normals, c, j, X[j])
    if k >= 2:
        for e, inner in ((0, 1), (k - 1, k - 2)):
            if off[e] > edge_offset:
                for a in range(3):
                    normals[e, a] = normals[inner, a]
    return X, normals


@_jit
def fuse_rays(points: NDArray, rays: NDArray, ends: NDArray, width_px: NDArray,
              all_widths: NDArray, fy: float, clearance_px: float, reach: float,
              gross_outlier: float, min_points: int, two_sided: bool, sigma: float,
              robust: int, min_outlier: float, min_spread: float, field_min_weight: float,
              min_weight: float, use_step: bool, step_side_weight: float,
              step_threshold: float, step_two_sided_only: bool, use_offset: bool,
              max_offset: float, field_mm: float, refit_with_field: bool,
              edge_offset: float) -> tuple[int, int, NDArray, NDArray, NDArray, NDArray,
                                           NDArray, NDArray, NDArray]:
    """The stages of ``core.vision.fusion.fuse`` after the picked pixels' rays, in one
    call: the laser points near the groove, the rays they support, a plane fit per ray
    (one per plate across a step), the rays met with the planes, the gap widths.

    ``points`` N×3 laser points (camera frame, mm); ``rays`` K×3 (z = 1) of the picked
    groove pixels, ``ends`` 2×K×3 the rays of the ends of their gap widths, ``width_px``
    K their widths and ``all_widths`` the whole groove's (px, NaN: not measured; their
    median widens the clearance ``clearance_px``, ≤ 0: none); ``fy`` px. The other
    arguments are ``FusionParams``' (``use_step``/``use_offset`` False where it has
    None). Returns (status: 0 a result, 1 too few points near the groove — ``count`` of
    them —, 2 no ray supported, 3 no fit spans a surface, 4 no point with the weight;
    count; the picked rays kept (K′ indices), their points K′×3, normals K′×3, weight
    sums, residual RMS (mm), gap widths (mm), signed steps (mm, NaN: one plate))."""
    z1 = np.zeros(0)
    z3 = np.zeros((0, 3))
    zi = np.zeros(0, np.int64)
    clearance = -1.0
    if clearance_px > 0:
        finite = all_widths[np.isfinite(all_widths)]
        half = 0.5 * np.median(finite) if finite.size else 0.0
        clearance = (clearance_px + half) / fy
    gx = rays[:, 0].copy()
    P, x, signed, n_near = near_groove(points, gx, rays[:, 1].copy(), clearance, reach,
                                       gross_outlier, min_points)
    if n_near < min_points or P.shape[0] < min_points:
        return 1, min(n_near, P.shape[0]), zi, z3, z3, z1, z1, z1, z1
    m = P.shape[0]
    origin = np.zeros(3)
    for i in range(m):
        for a in range(3):
            origin[a] += P[i, a]
    origin /= m
    Q = P - origin
    reach_x = 1.2 * reach / origin[2]
    index, lo, hi = supported(x, gx, reach_x, min_points, two_sided)
    s = index.size
    if s == 0:
        return 2, 0, zi, z3, z3, z1, z1, z1, z1
    r = np.empty((s, 3))
    unit = np.empty((s, 3))
    for j in range(s):
        for a in range(3):
            r[j, a] = rays[index[j], a]
        norm = np.sqrt(r[j, 0] * r[j, 0] + r[j, 1] * r[j, 1] + r[j, 2] * r[j, 2])
        for a in range(3):
            unit[j, a] = r[j, a] / norm
    c, n, var, var1, wsum, count = plane_fits(P, Q, lo, hi, unit, reach, sigma, robust,
                                              min_outlier)
    good = np.empty(s, np.bool_)
    any_count = False
    fit_weight = min(field_min_weight, min_weight)
    for j in range(s):
        for a in range(3):
            c[j, a] += origin[a]
        denom = n[j, 0] * r[j, 0] + n[j, 1] * r[j, 1] + n[j, 2] * r[j, 2]
        good[j] = (count[j] >= min_points and var1[j] >= min_spread * min_spread
                   and wsum[j] >= fit_weight and abs(denom) > 1e-6)
        any_count = any_count or count[j] >= min_points
    step = np.full(s, np.nan)
    stepped = np.zeros(s, np.bool_)
    if use_step:
        c, n, good, step, var, stepped = two_plates(
            P, x, signed, origin, gx[index], reach_x, unit, reach, sigma, robust,
            min_outlier, min_points, min_spread, step_side_weight, step_threshold,
            step_two_sided_only, c, n, good, var, r)
    off = off_ray(c, unit) if use_offset else np.zeros(s)
    if use_offset:
        for j in range(s):
            good[j] = good[j] and off[j] <= max_offset
    if not any_count:
        return 2, 0, zi, z3, z3, z1, z1, z1, z1
    g = np.flatnonzero(good)
    if g.size == 0:
        return 3, 0, zi, z3, z3, z1, z1, z1, z1
    X, normals = ray_points(c[g], n[g], r[g], wsum[g], stepped[g], off[g], field_mm,
                            refit_with_field, edge_offset)
    out = np.flatnonzero(wsum[g] >= min_weight)
    if out.size == 0:
        return 4, 0, zi, z3, z3, z1, z1, z1, z1
    keep = g[out]  # (of the supported rays)
    X, normals = X[out], normals[out]
    step_k = step[keep]
    rms = np.sqrt(np.maximum(var[keep], 0.0))
    picked = index[keep]
    e0 = np.empty((keep.size, 3))
    e1 = np.empty((keep.size, 3))
    for i in range(keep.size):
        for a in range(3):
            e0[i, a] = ends[0, picked[i], a]
            e1[i, a] = ends[1, picked[i], a]
    level = np.where(np.isfinite(step_k), step_k, 0.0)
    widths = gap_widths(width_px[picked], e0, e1, X, normals, level)
    return 0, keep.size, picked, X, normals, wsum[keep], rms, widths, step_k
