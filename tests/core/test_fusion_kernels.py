"""The compiled fusion kernels against a direct numpy evaluation of the same formulas."""

import numpy as np
import pytest

from core.vision import _fusion_kernels as kernels


def _reference(P, unit, reach, sigma):
    """Weighted centroid, normal (smallest eigenvector, toward the camera) and the two
    smallest eigenvalues, by np.linalg.eigh."""
    out = []
    for r in unit:
        d2 = np.einsum("ij,ij->i", P, P) - (P @ r) ** 2
        w = np.where(d2 <= reach**2, np.exp(-0.5 * d2 / sigma**2), 0.0)
        c = w @ P / w.sum()
        S = (w[:, None] * (P - c)).T @ (P - c) / w.sum()
        evals, evecs = np.linalg.eigh(S)
        n = evecs[:, 0] * (-1.0 if evecs[:, 0] @ r > 0 else 1.0)
        out.append((c, n, evals[0], evals[1], w.sum(), int((w > 0).sum())))
    return out


@pytest.mark.parametrize("seed", range(5))
def test_plane_fits_match_eigh(seed):
    rng = np.random.default_rng(seed)
    # a tilted, slightly curved surface 30 mm in front of the camera, with noise
    xy = rng.uniform(-6, 6, size=(2000, 2))
    tilt = rng.uniform(-0.5, 0.5, size=2)
    z = 30 + xy @ tilt + 0.01 * (xy**2).sum(axis=1) + rng.normal(0, 0.003, len(xy))
    P = np.column_stack([xy, z])
    P = P[np.argsort(P[:, 0] / P[:, 2])]
    rays = np.column_stack([rng.uniform(-0.1, 0.1, (8, 2)), np.ones(8)])
    unit = rays / np.linalg.norm(rays, axis=1, keepdims=True)
    lo, hi = np.zeros(8, np.int64), np.full(8, len(P), np.int64)
    origin = P.mean(axis=0)
    C, N, var0, var1, wsum, count = kernels.plane_fits(P, P - origin, lo, hi, unit,
                                                          1.8, 0.6, 0, 0.02)
    for j, (c, n, l0, l1, ws, cnt) in enumerate(_reference(P, unit, 1.8, 0.6)):
        assert count[j] == cnt
        assert wsum[j] == pytest.approx(ws, rel=1e-9)
        np.testing.assert_allclose(C[j] + origin, c, atol=1e-9)
        np.testing.assert_allclose(N[j], n, atol=1e-9)
        assert var0[j] == pytest.approx(l0, rel=1e-6, abs=1e-12)
        assert var1[j] == pytest.approx(l1, rel=1e-6)


def test_plane_fits_robust_refit_drops_an_outlier_cluster():
    rng = np.random.default_rng(7)
    xy = rng.uniform(-3, 3, size=(1500, 2))
    P = np.column_stack([xy, 30 + rng.normal(0, 0.002, len(xy))])
    P[:60, 2] += 0.3  # a biased cluster (e.g. stripe ends at the gap)
    unit = np.array([[0.0, 0.0, 1.0]])
    lo, hi = np.array([0]), np.array([len(P)])
    args = (P, P - P.mean(axis=0), lo, hi, unit, 1.8, 0.6)
    _, _, var_plain, *_ = kernels.plane_fits(*args, 0, 0.02)
    C1, N1, var_robust, *_ = kernels.plane_fits(*args, 1, 0.02)
    assert np.sqrt(var_robust[0]) < 0.004 < np.sqrt(var_plain[0])
    assert abs(C1[0, 2] + P[:, 2].mean() - 30.0) < 0.001  # the cluster no longer pulls
    np.testing.assert_allclose(N1[0], [0, 0, -1], atol=1e-3)


def test_normal_field_is_exact_on_a_sphere():
    # plane-fit normals of a sphere belong to their centroids, which one-sided support
    # puts off the rays' points; the sphere's normal field is linear in position, so
    # the fitted field evaluated at X must give the sphere's normal at X itself
    rng = np.random.default_rng(3)
    R, centre = 80.0, np.array([0.0, 0.0, 110.0])

    def on_sphere(s, t):  # points of the sphere's cap facing the camera
        d = np.column_stack([np.sin(s / R), np.sin(t / R), -np.ones_like(s)])
        return centre + R * d / np.linalg.norm(d, axis=1, keepdims=True)

    s = np.linspace(-5, 5, 30)
    X = on_sphere(s, np.zeros_like(s))
    C = on_sphere(s + rng.uniform(-1, 1, s.size), rng.uniform(-1, 1, s.size))
    N = (centre - C) / R  # toward the camera
    truth = (centre - X) / R
    out = kernels.normal_field(C, N, X, np.ones(s.size), 3.0, 1e-6, 6)
    err_fits = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", N, truth), -1, 1)))
    err = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", out, truth), -1, 1)))
    assert np.median(err_fits) > 0.3  # the fits' own normals are off by offset / R
    assert err.max() < 0.005


def _near_reference(P, gx, gy, clearance, reach):
    """The points near the groove as numpy expressions: (P, x, signed), sorted by x."""
    z = P[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        x, y = P[:, 0] / z, P[:, 1] / z
    slope = np.interp(x, 0.5 * (gx[1:] + gx[:-1]), np.diff(gy) / np.diff(gx))
    signed = (y - np.interp(x, gx, gy, left=np.nan, right=np.nan)) / np.sqrt(1 + slope**2)
    across = np.abs(signed)
    with np.errstate(invalid="ignore"):
        keep = (across > clearance) & (across * z <= 1.2 * reach) & (z > 0)
    order = np.argsort(x[keep], kind="stable")
    return P[keep][order], x[keep][order], signed[keep][order]


@pytest.mark.parametrize("seed", range(4))
def test_near_groove_matches_numpy(seed):
    """Points on both sides of a curved groove, some beyond its ends, behind the camera,
    on it, in no particular order (odd seeds) or along the groove as a stripe's are:
    the same points, distances and order as numpy's interp/argsort give."""
    rng = np.random.default_rng(seed)
    gx = np.sort(rng.uniform(-0.3, 0.3, 30))
    gy = 0.05 * np.sin(6 * gx) + 0.01
    n = 3000
    P = np.empty((n, 3))
    P[:, 2] = rng.uniform(80, 120, n)
    P[:, 0] = rng.uniform(-0.35, 0.35, n) * P[:, 2]  # some beyond the groove's ends
    P[:, 1] = (0.05 * np.sin(6 * P[:, 0] / P[:, 2]) + 0.01
               + rng.uniform(-0.04, 0.04, n)) * P[:, 2]
    P[:40, 2] *= -1  # behind the camera
    P[40:60, 1] = (0.05 * np.sin(6 * P[40:60, 0] / P[40:60, 2]) + 0.01) * P[40:60, 2]
    if seed % 2:
        rng.shuffle(P)
    else:
        P = P[np.argsort(P[:, 0] / np.abs(P[:, 2]))]
    clearance, reach = 0.002, 1.8
    Pk, xk, sk, count = kernels.near_groove(P, gx, gy, clearance, reach, np.inf, 10**9)
    Pr, xr, sr = _near_reference(P, gx, gy, clearance, reach)
    assert count == len(Pr) and 100 < len(Pr) < n - 100  # (a real selection)
    np.testing.assert_array_equal(Pk, Pr)
    np.testing.assert_allclose(xk, xr, rtol=0, atol=1e-15)
    np.testing.assert_allclose(sk, sr, rtol=0, atol=1e-14)


@pytest.mark.parametrize("seed", range(3))
def test_depth_inliers_drop_the_injected_outliers(seed):
    """A curved surface seen as a strip along a groove (nearly collinear monomials),
    with stray points 1.5–5 mm off it: exactly those are dropped at a 1 mm limit."""
    rng = np.random.default_rng(seed)
    n = 2000
    u = rng.uniform(-0.3, 0.3, n)
    v = 0.12 + rng.uniform(-0.02, 0.02, n)
    z = 100 + 8 * u + 30 * v + 20 * u * u - 5 * u * v + rng.normal(0, 0.01, n)
    stray = rng.choice(n, 60, replace=False)
    z[stray] += rng.choice([-1, 1], 60) * rng.uniform(1.5, 5.0, 60)
    P = np.stack([u * z, v * z, z], axis=1)
    keep = kernels.depth_inliers(P, 1.0, 4)
    expected = np.ones(n, bool)
    expected[stray] = False
    np.testing.assert_array_equal(keep, expected)
