"""Compiled stages of the laser stripes' extraction and triangulation: the weak peaks,
the Hough seed (OpenCV's ``HoughLinesPointSet`` in its own arithmetic), the stripe's
fit, its longest run and its second piece beyond a high-low step, the crossing's
clearance, the rays' intersection with the light planes. Private to
:mod:`core.vision.laser`, which documents the method.

Numba loops, because each stage is a few dozen array operations on a few hundred peaks
per stripe: their per-call overhead, not the arithmetic, was its cost.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from core.vision._fits import _quadratic, local_median, refit_quadratic

_jit = numba.njit(cache=True, nogil=True)


@_jit
def _line(x: NDArray, y: NDArray, sel: NDArray) -> tuple[float, float]:
    """Least-squares y = slope·x + icpt over the points ``sel``."""
    m = sel.size
    xm = ym = 0.0
    for i in sel:
        xm += x[i]
        ym += y[i]
    xm /= m
    ym /= m
    sxx = sxy = 0.0
    for i in sel:
        sxx += (x[i] - xm) ** 2
        sxy += (x[i] - xm) * (y[i] - ym)
    slope = sxy / sxx if sxx > 0 else 0.0
    return slope, ym - slope * xm


@_jit
def second_piece(u: NDArray, v: NDArray, first: NDArray, taken: NDArray, u0: float,
                 a: float, b: float, c: float, max_jump: float, tolerance: float,
                 max_tilt: float) -> NDArray:
    """Indices of the free peaks (not ``taken``; peaks at ``u``, ``v``) that continue the
    stripe whose first piece is the peaks ``first`` (its quadratic v = a·t² + b·t + c,
    t = u − u0) beyond one of its ends: a straight piece parallel to the first piece's
    end (|tilt| ≤ ``max_tilt``, as a slope), offset across it by 2 px to ``max_jump``,
    that starts where the first piece ends (overlapping it by at most ``max_jump`` along
    the stripe) and holds at least 8 peaks; the larger of the two ends' pieces. Empty
    when none."""
    free = np.flatnonzero(~taken)
    none = np.zeros(0, np.int64)
    if free.size < 8 or first.size < 8:
        return none
    uf, vf = u[free], v[free]
    lo_end, hi_end = u[first].min(), u[first].max()
    best = none
    along = np.empty(free.size)
    across = np.empty(free.size)
    cand = np.empty(free.size, np.bool_)
    for side in range(2):
        end = lo_end if side == 0 else hi_end
        t = end - u0
        slope = 2.0 * a * t + b
        h = np.hypot(1.0, slope)
        d0, d1 = 1.0 / h, slope / h  # along the stripe; across: (−d1, d0)
        o0, o1 = end, (a * t + b) * t + c
        n_cand = 0
        for i in range(free.size):
            r0, r1 = uf[i] - o0, vf[i] - o1
            along[i] = r0 * d0 + r1 * d1
            across[i] = r0 * -d1 + r1 * d0
            outward = along[i] if end == hi_end else -along[i]
            cand[i] = (outward > -max_jump and abs(across[i]) <= max_jump
                       and abs(across[i]) >= 2.0)
            n_cand += cand[i]
        if n_cand < 8:
            continue
        # the offset most peaks share: 2 px bins, each counted with its neighbours in
        # the sorted list of occupied bins
        idx = np.flatnonzero(cand)
        bins = np.sort(np.rint(across[idx] / 2.0))
        vals = np.empty(bins.size)
        counts = np.zeros(bins.size, np.int64)
        k = -1
        for i in range(bins.size):
            if k < 0 or bins[i] != vals[k]:
                k += 1
                vals[k] = bins[i]
            counts[k] += 1
        n_bins = k + 1
        top, top_k = -1, 0
        for i in range(n_bins):
            s = counts[i] + (counts[i + 1] if i + 1 < n_bins else 0) + (
                counts[i - 1] if i > 0 else 0)
            if s > top:
                top, top_k = s, i
        sel = idx[np.abs(across[idx] - 2.0 * vals[top_k]) <= 4.0]
        for _ in range(2):
            if sel.size < 8:
                break
            tilt, icpt = _line(along, across, sel)
            if abs(tilt) > max_tilt:
                sel = none
                break
            sel = np.flatnonzero(cand & (np.abs(tilt * along + icpt - across) <= tolerance))
        if sel.size >= 8 and sel.size > best.size:
            best = free[sel]
    return best


@_jit
def hough_line(x: NDArray, y: NDArray, min_rho: float, max_rho: float, rho_step: float,
               min_theta: float, max_theta: float, theta_step: float
               ) -> tuple[int, float, float]:
    """The strongest line (votes, ρ px, θ rad) of the points (``x``, ``y``: float32)
    through cells of ``rho_step`` × ``theta_step`` over [``min_rho``, ``max_rho``] ×
    [``min_theta``, ``max_theta``): OpenCV's ``HoughLinesPointSet`` with one line and a
    threshold of 1, in its float32 arithmetic (same cells, same votes, the first of equal
    cells in its order; votes ≤ 1: no line). The strongest cell first in that order is
    always a local maximum, so no local-maximum scan is needed."""
    irho = np.float32(1.0) / np.float32(rho_step)
    irho_min = np.float32(np.float32(min_rho) * irho)
    numangle = int(np.floor((max_theta - min_theta) / theta_step)) + 1
    if numangle > 1 and abs(np.pi - (numangle - 1) * theta_step) < theta_step / 2:
        numangle -= 1
    numrho = int(np.rint((max_rho - min_rho + 1) / rho_step))
    tab_sin = np.empty(numangle, np.float32)
    tab_cos = np.empty(numangle, np.float32)
    ang = np.float32(min_theta)
    for n in range(numangle):
        tab_sin[n] = np.float32(np.sin(np.float64(ang)) * np.float64(irho))
        tab_cos[n] = np.float32(np.cos(np.float64(ang)) * np.float64(irho))
        ang = np.float32(ang + np.float32(theta_step))
    # one angle's row of the accumulator at a time, reset through the cells it voted for;
    # the strongest cell kept as the votes come in (on equal votes the first in
    # OpenCV's order: smaller angle, then smaller ρ)
    acc = np.zeros(numrho + 1, np.int32)
    cell = np.empty(x.size, np.int32)
    best = bn = br = 0
    for n in range(numangle):
        cs, sn = tab_cos[n], tab_sin[n]
        for i in range(x.size):  # (vectorised: no dependence between the points)
            t = np.float32(np.float32(x[i] * cs) + np.float32(y[i] * sn))
            cell[i] = np.int32(np.rint(np.float32(t - irho_min)))
        for i in range(x.size):
            r = cell[i]
            if 0 <= r <= numrho:
                acc[r] += 1
                if acc[r] > best or (acc[r] == best and n == bn and r < br):
                    best, bn, br = acc[r], n, r
        for i in range(x.size):
            if 0 <= cell[i] <= numrho:
                acc[cell[i]] = 0
    rho = np.float32(np.float32(min_rho) + np.float32(br) * np.float32(rho_step))
    theta = np.float32(np.float32(min_theta) + np.float32(bn) * np.float32(theta_step))
    return best, np.float64(rho), np.float64(theta)


@_jit
def weak_peaks(peak: NDArray, width: NDArray, min_peak: float, min_relative: float,
               min_width_fraction: float) -> NDArray:
    """Mask of the column peaks that are not stripe points: below ``min_peak`` or
    ``min_relative`` of the 90th percentile of ``peak`` (the lower of the two values
    around it), or — when 10 or more are strong — narrower (``width``, rows above half
    the peak) than ``min_width_fraction`` of the strong ones' median width."""
    n = peak.size
    weak = np.ones(n, np.bool_)
    if n == 0:
        return weak
    k90 = int(0.9 * (n - 1))
    level = np.partition(peak, k90)[k90]
    # (in the peaks' float32, as numpy compares a float32 array with a Python float)
    floor = np.float32(max(min_peak, min_relative * np.float64(level)))
    n_strong = 0
    for i in range(n):
        weak[i] = not peak[i] >= floor
        n_strong += not weak[i]
    if n_strong >= 10:
        # the strong peaks' median width, from the histogram of widths (whole rows)
        counts = np.zeros(width.max() + 1, np.int64)
        for i in range(n):
            if not weak[i]:
                counts[width[i]] += 1
        h = n_strong // 2
        lower = upper = -1
        seen = 0
        for w in range(counts.size):
            seen += counts[w]
            if lower < 0 and seen >= h:  # (the h-th smallest, rank h − 1)
                lower = w
            if seen >= h + 1:  # rank h
                upper = w
                break
        median = float(upper) if n_strong % 2 else 0.5 * (lower + upper)
        for i in range(n):
            weak[i] = weak[i] or not width[i] >= min_width_fraction * median
    return weak


@_jit
def _by_u(u: NDArray, idx: NDArray) -> NDArray:
    """``idx`` in increasing ``u[idx]`` (stable: equal u keep their order)."""
    return idx[np.argsort(u[idx], kind="mergesort")]


@_jit
def fit_stripe(u: NDArray, v: NDArray, taken: NDArray, min_theta: float, max_theta: float,
               diag: float, rho_step: float, seed_tolerance: float, tolerances: NDArray
               ) -> tuple[NDArray, float, float, float, float, bool]:
    """Indices of the free peaks (not ``taken``) forming the stripe whose normal angle
    lies in [``min_theta``, ``max_theta``), and its quadratic (u0, a, b, c, ok): the
    strongest Hough line of every other free peak (ρ steps ``rho_step``, θ steps 2°)
    seeds the peaks within ``seed_tolerance`` of it, refitted with each of the shrinking
    ``tolerances`` (6 points at least). Not ok: no stripe."""
    none = np.zeros(0, np.int64)
    free = np.flatnonzero(~taken)
    if free.size < 6:
        return none, 0.0, 0.0, 0.0, 0.0, False
    m = (free.size + 1) // 2
    x = np.empty(m, np.float32)
    y = np.empty(m, np.float32)
    for k in range(m):
        x[k] = u[free[2 * k]]
        y[k] = v[free[2 * k]]
    votes, rho, theta = hough_line(x, y, -diag, diag, rho_step, min_theta, max_theta,
                                   np.radians(2.0))
    if votes <= 1:
        return none, 0.0, 0.0, 0.0, 0.0, False
    uf, vf = u[free], v[free]
    cos, sin = np.cos(theta), np.sin(theta)
    seed = np.empty(free.size, np.bool_)
    for i in range(free.size):
        seed[i] = abs(uf[i] * cos + vf[i] * sin - rho) <= seed_tolerance
    inl, u0, a, b, c, ok = refit_quadratic(uf, vf, seed, tolerances, 6)
    if not ok:
        return none, 0.0, 0.0, 0.0, 0.0, False
    return free[inl], u0, a, b, c, True


@_jit
def longest_run(u: NDArray, v: NDArray, inl: NDArray, u0: float, a: float, b: float,
                c: float, taken: NDArray, tolerance: float, max_gap: float
                ) -> tuple[NDArray, float, float, float, float]:
    """A fit that straddles the two pieces of a stripe broken by a high-low step keeps
    the outer ends of both with a hole between: the longest run of the inliers ``inl``
    (no hole over ``max_gap`` along u), refitted, and the free peaks within
    ``tolerance`` of its curve that continue it without a hole; the inliers and their
    quadratic as they are when there is no hole (or the run is under 6 peaks)."""
    order = _by_u(u, inl)
    n = order.size
    best_lo = best_hi = 0
    best_span = -1.0
    lo = 0
    holes = False
    for i in range(1, n + 1):
        if i == n or u[order[i]] - u[order[i - 1]] > max_gap:
            holes = holes or i < n
            span = u[order[i - 1]] - u[order[lo]]
            if span > best_span:
                best_span, best_lo, best_hi = span, lo, i
            lo = i
    if not holes:
        return inl, u0, a, b, c
    run = order[best_lo:best_hi]
    if run.size < 6:
        return inl, u0, a, b, c
    ones = np.ones(run.size, np.bool_)
    u0, a, b, c, _ = _quadratic(u[run], v[run], ones)
    free = np.flatnonzero(~taken)
    near_mask = np.empty(free.size, np.bool_)
    for i in range(free.size):
        t = u[free[i]] - u0
        near_mask[i] = abs((a * t + b) * t + c - v[free[i]]) <= tolerance
    near = _by_u(u, free[near_mask])
    un = u[near]
    lo = np.searchsorted(un, u[run[0]])
    hi = np.searchsorted(un, u[run[-1]])
    while lo > 0 and not un[lo] - un[lo - 1] > max_gap:
        lo -= 1
    while hi < near.size - 1 and not un[hi + 1] - un[hi] > max_gap:
        hi += 1
    keep = near[lo:hi + 1] if near.size else run
    if keep.size < 6:
        return run, u0, a, b, c
    u0, a, b, c, _ = _quadratic(u[keep], v[keep], np.ones(keep.size, np.bool_))
    return keep, u0, a, b, c


@_jit
def plane_stripe(u: NDArray, v: NDArray, peak: NDArray, taken: NDArray, min_theta: float,
                 max_theta: float, diag: float, rho_step: float, seed_tolerance: float,
                 tolerances: NDArray, piece_tolerance: float, max_gap: float,
                 max_jump: float, max_tilt: float, min_local_peak: float
                 ) -> tuple[NDArray, float, float, float, float, bool]:
    """One light plane's stripe among the peaks not ``taken`` (marks its peaks taken):
    :func:`fit_stripe`, :func:`longest_run`, :func:`second_piece` beyond a step; its
    peaks in increasing u (equal u in index order), without those dimmer than
    ``min_local_peak`` of the median peak of their ±4 neighbours along it (where the
    stripe runs over a dark scratch it dims, and where the scratch covers part of its
    profile the centre is biased by pixels); and its quadratic (u0, a, b, c, ok)."""
    inl, u0, a, b, c, ok = fit_stripe(u, v, taken, min_theta, max_theta, diag, rho_step,
                                      seed_tolerance, tolerances)
    if ok:
        inl, u0, a, b, c = longest_run(u, v, inl, u0, a, b, c, taken, piece_tolerance,
                                       max_gap)
        taken[inl] = True
        more = second_piece(u, v, inl, taken, u0, a, b, c, max_jump, piece_tolerance,
                            max_tilt)
        taken[more] = True
        inl = np.concatenate((inl, more))
    order = _by_u(u, inl)
    p = peak[order]
    if p.size >= 5:
        around = local_median(p, 4)
        fraction = np.float32(min_local_peak)  # (the peaks' float32 arithmetic)
        bright = np.empty(p.size, np.bool_)
        for i in range(p.size):
            bright[i] = p[i] >= fraction * around[i]
        order = order[bright]
    return order, u0, a, b, c, ok


@_jit
def clear_of(u: NDArray, v: NDArray, idx: NDArray, u0: float, a: float, b: float, c: float,
             clearance: float) -> NDArray:
    """Mask over ``idx`` of the points (``u[idx]``, ``v[idx]`` px) farther than
    ``clearance`` (px, normal to the curve, to first order) from the quadratic
    v = a·t² + b·t + c, t = u − u0."""
    keep = np.empty(idx.size, np.bool_)
    for k in range(idx.size):
        i = idx[k]
        t = u[i] - u0
        slope = 2.0 * a * t + b
        keep[k] = abs(v[i] - ((a * t + b) * t + c)) / np.sqrt(1.0 + slope * slope) > clearance
    return keep


@_jit
def gather_uv(u: NDArray, v: NDArray, idx: NDArray) -> NDArray:
    """The points ``idx`` of ``u``, ``v`` as an N×2 array."""
    out = np.empty((idx.size, 2))
    for k in range(idx.size):
        out[k, 0] = u[idx[k]]
        out[k, 1] = v[idx[k]]
    return out


@_jit
def on_planes(xy: NDArray, plane: NDArray, normals: NDArray, offsets: NDArray
              ) -> tuple[NDArray, NDArray]:
    """Points (N×3, mm, camera frame) where the rays S = (x, y, 1) through the
    undistorted normalized coordinates ``xy`` (N×2) meet their light planes
    (``plane`` N indices into ``normals`` P×3 and ``offsets`` P, nᵀQ = d):
    Q = d / (nᵀS) · S; and the mask of the rays that meet their plane in front of the
    camera (the others' points NaN)."""
    n = xy.shape[0]
    points = np.empty((n, 3))
    ok = np.empty(n, np.bool_)
    for i in range(n):
        k = plane[i]
        x, y = xy[i, 0], xy[i, 1]
        denom = x * normals[k, 0] + y * normals[k, 1] + normals[k, 2]
        scale = offsets[k] / denom if abs(denom) > 1e-12 else np.nan
        ok[i] = scale > 0
        if not ok[i]:
            scale = np.nan
        points[i, 0] = x * scale
        points[i, 1] = y * scale
        points[i, 2] = scale
    return points, ok
