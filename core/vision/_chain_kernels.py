"""Compiled kernels of the improved groove detector's chaining: candidates linked into
tracklets along the columns, a chain grown from the strongest tracklet across gaps
(preferring the straight continuation), corners refined, outliers repaired. Private to
:mod:`core.vision.groove`, which documents the method.
"""

from __future__ import annotations

import numba
import numpy as np

_jit = numba.njit(cache=True, nogil=True)

#: a join's change of direction (slope, px/px) that costs as much as a position misfit of
#: the whole tolerance (beyond the slack below): a scratch crossing at 15° (0.27) costs 2.1
TURN_TOLERANCE = 0.1
#: … above this (slope): what a short tracklet's direction is uncertain by (about 3.5°)
TURN_SLACK = 0.06
#: the points a direction is taken over (40 px)
TURN_POINTS = 10
#: how many of a tracklet's first points beyond a chain's end may lie off its line (a
#: tracklet linked along a crossing scratch into the groove: 8 columns, 32 px)
ENTRY_POINTS = 8


@_jit
def link_tracks(u: np.ndarray, v: np.ndarray, ok: np.ndarray, tol: float, tol_slope: float,
                max_slope: float, max_skip: int) -> np.ndarray:
    """Tracklets through the candidates ``v`` (n×k rows; ``ok`` usable) of columns at
    ``u`` (n): left to right, each candidate joins the open track that predicts it best
    (its last point plus the slope of its last points), within ``tol`` + ``tol_slope``
    × columns skipped; one candidate per track and column, nearest pairs first; the rest
    start new tracks. A track closes after ``max_skip`` columns without a candidate.
    Returns the track id of every candidate (n×k, −1 unused)."""
    n, k = v.shape
    tid = np.full((n, k), -1, np.int64)
    cap = n * k + 1
    last_j = np.zeros(cap, np.int64)
    last_v = np.zeros(cap)
    slope = np.zeros(cap)
    length = np.zeros(cap, np.int64)
    prev_j = np.zeros(cap, np.int64)
    prev_v = np.zeros(cap)
    open_ids = np.zeros(cap, np.int64)
    n_open = 0
    n_tracks = 0
    cost = np.zeros((cap, k))
    taken_q = np.zeros(k, np.bool_)  # (per column, reset: no allocation in the loop)
    taken_a = np.zeros(cap, np.bool_)
    for j in range(n):
        # close stale tracks
        m = 0
        for a in range(n_open):
            t = open_ids[a]
            if j - last_j[t] <= max_skip + 1:
                open_ids[m] = t
                m += 1
        n_open = m
        for a in range(n_open):
            t = open_ids[a]
            du = u[j] - u[last_j[t]]
            pred = last_v[t] + slope[t] * du
            allow = tol + tol_slope * (j - last_j[t] - 1)
            for q in range(k):
                if not ok[j, q]:
                    cost[a, q] = np.inf
                    continue
                e = abs(v[j, q] - pred)
                cost[a, q] = e if e <= allow else np.inf
        taken_q[:] = False
        taken_a[:n_open] = False
        while True:
            best = np.inf
            ba = -1
            bq = -1
            for a in range(n_open):
                if taken_a[a]:
                    continue
                for q in range(k):
                    if not taken_q[q] and cost[a, q] < best:
                        best = cost[a, q]
                        ba = a
                        bq = q
            if ba < 0:
                break
            taken_a[ba] = True
            taken_q[bq] = True
            t = open_ids[ba]
            tid[j, bq] = t
            # slope from the previous point (smoothed), bounded
            du = u[j] - u[last_j[t]]
            s_new = (v[j, bq] - last_v[t]) / du
            if length[t] >= 2:
                s_new = (v[j, bq] - prev_v[t]) / (u[j] - u[prev_j[t]])
            slope[t] = min(max(s_new, -max_slope), max_slope)
            prev_j[t] = last_j[t]
            prev_v[t] = last_v[t]
            last_j[t] = j
            last_v[t] = v[j, bq]
            length[t] += 1
        for q in range(k):
            if ok[j, q] and not taken_q[q]:
                t = n_tracks
                n_tracks += 1
                tid[j, q] = t
                last_j[t] = j
                last_v[t] = v[j, q]
                slope[t] = 0.0
                length[t] = 1
                prev_j[t] = j
                prev_v[t] = v[j, q]
                open_ids[n_open] = t
                n_open += 1
    return tid


@_jit
def _line_of(u: np.ndarray, v: np.ndarray, lo: int, hi: int) -> tuple[float, float]:
    n = hi - lo
    xm = 0.0
    ym = 0.0
    for a in range(lo, hi):
        xm += u[a]
        ym += v[a]
    xm /= n
    ym /= n
    sxx = 0.0
    sxy = 0.0
    for a in range(lo, hi):
        sxx += (u[a] - xm) ** 2
        sxy += (u[a] - xm) * (v[a] - ym)
    slope = sxy / sxx if sxx > 0.0 else 0.0
    return slope, ym - slope * xm


@_jit
def _edge_line(pid: np.ndarray, plo: np.ndarray, phi: np.ndarray, count: int, start: np.ndarray,
               U: np.ndarray, V: np.ndarray, left: bool, k: int) -> tuple[float, float, int]:
    """(slope, v at the end, flat index of the end point) of the line through the last
    ``k`` points of a chain's side: pieces ``pid/plo/phi`` (track, offsets) in order from
    the middle outward, ``count`` of them."""
    xs = np.empty(k)
    ys = np.empty(k)
    m = 0
    end = -1
    for a in range(count - 1, -1, -1):
        s0 = start[pid[a]]
        # the piece's points from its outer end inward
        first, stop, step = (plo[a], phi[a], 1) if left else (phi[a] - 1, plo[a] - 1, -1)
        for o in range(first, stop, step):
            if m >= k:
                break
            xs[m] = U[s0 + o]
            ys[m] = V[s0 + o]
            if end < 0:
                end = s0 + o
            m += 1
        if m >= k:
            break
    slope, icpt = _line_of(xs, ys, 0, m)
    return slope, icpt + slope * U[end], end


@_jit
def grow_chain(seed: int, start: np.ndarray, size: np.ndarray, depth: np.ndarray,
               J: np.ndarray, U: np.ndarray, V: np.ndarray, link_tol: float, step: float
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """The chain grown from tracklet ``seed`` (see :func:`core.vision.groove._chain_from`).

    Tracklets are stored flat: tracklet t holds the points ``start[t]:start[t]+size[t]``
    of ``J`` (column index, increasing), ``U`` (u px) and ``V`` (v px). Returns the
    chain's pieces in order along u — (tracklet, first offset, end offset) — and the sum
    of the joins' misfits."""
    n_t = start.size
    usable = np.empty(n_t, np.bool_)
    for t in range(n_t):
        usable[t] = depth[t] <= depth[seed] + 0.2
    usable[seed] = False
    first = np.empty(n_t, np.int64)
    last = np.empty(n_t, np.int64)
    for t in range(n_t):
        first[t] = J[start[t]]
        last[t] = J[start[t] + size[t] - 1]
    # per side, pieces from the middle outward (the seed is piece 0 of the right side)
    r_id = np.empty(n_t + 1, np.int64)
    r_lo = np.empty(n_t + 1, np.int64)
    r_hi = np.empty(n_t + 1, np.int64)
    l_id = np.empty(n_t + 1, np.int64)
    l_lo = np.empty(n_t + 1, np.int64)
    l_hi = np.empty(n_t + 1, np.int64)
    r_id[0], r_lo[0], r_hi[0] = seed, 0, size[seed]
    n_r = 1
    n_l = 0
    misfit = 0.0
    o_cost = np.empty(n_t)
    o_gap = np.empty(n_t)
    o_lo = np.empty(n_t, np.int64)
    o_hi = np.empty(n_t, np.int64)
    o_id = np.empty(n_t, np.int64)
    for direction in (1, -1):
        while True:
            if direction > 0:
                slope, v_end, e = _edge_line(r_id, r_lo, r_hi, n_r, start, U, V, False, 6)
            elif n_l > 0:
                slope, v_end, e = _edge_line(l_id, l_lo, l_hi, n_l, start, U, V, True, 6)
            else:  # the seed's left end: its first points
                slope, v_end, e = _edge_line(r_id, r_lo, r_hi, 1, start, U, V, True, 6)
            end_j = J[e]
            n_o = 0
            for t in range(n_t):
                if not usable[t]:
                    continue
                if direction > 0 and last[t] <= end_j:
                    continue
                if direction < 0 and first[t] >= end_j:
                    continue
                cost, gap, lo, hi = _join(t, direction, e, slope, v_end, start, size, J, U, V,
                                          link_tol, step)
                if cost < 0.0:
                    continue
                o_cost[n_o], o_gap[n_o], o_lo[n_o], o_hi[n_o], o_id[n_o] = cost, gap, lo, hi, t
                n_o += 1
            if n_o == 0:
                break
            best = _best_join(o_cost[:n_o], o_gap[:n_o], step)
            t = o_id[best]
            usable[t] = False
            misfit += o_cost[best]
            if direction > 0:
                r_id[n_r], r_lo[n_r], r_hi[n_r] = t, o_lo[best], o_hi[best]
                n_r += 1
            else:
                l_id[n_l], l_lo[n_l], l_hi[n_l] = t, o_lo[best], o_hi[best]
                n_l += 1
    ids = np.concatenate((l_id[:n_l][::-1], r_id[:n_r]))  # the left side outermost first
    los = np.concatenate((l_lo[:n_l][::-1], r_lo[:n_r]))
    his = np.concatenate((l_hi[:n_l][::-1], r_hi[:n_r]))
    return ids, los, his, misfit


@_jit
def _join(t: int, direction: int, e: int, slope: float, v_end: float, start: np.ndarray,
          size: np.ndarray, J: np.ndarray, U: np.ndarray, V: np.ndarray, link_tol: float,
          step: float) -> tuple[float, float, int, int]:
    """Tracklet ``t`` as the chain's next piece beyond its end point ``e`` (flat index;
    the line ``v_end + slope·du`` through it) in ``direction``: (misfit / tolerance, the
    gap in u px, the piece's first and end offset in t); misfit −1 when it does not fit
    (off the line, or too short for the gap it jumps). The piece starts at the first of
    the tracklet's next ``ENTRY_POINTS`` points that is on the line: a tracklet may run
    along a crossing scratch into the groove (linked at the crossing), and only its part
    on the groove continues the chain."""
    end_j = J[e]
    s0 = start[t]
    lo, hi = 0, size[t]
    if direction > 0:
        while lo < hi and J[s0 + lo] <= end_j:
            lo += 1
    else:
        while hi > lo and J[s0 + hi - 1] >= end_j:
            hi -= 1
    if hi - lo < 2:
        return -1.0, 0.0, lo, hi
    gap, tol, resid = 0.0, 1.0, np.inf
    for _ in range(ENTRY_POINTS):
        if hi - lo < 2:
            break
        near = s0 + lo if direction > 0 else s0 + hi - 1
        du = U[near] - U[e]
        gap = abs(du)
        tol = link_tol + 0.04 * gap + 0.5 * np.sqrt(gap)
        resid = abs(V[near] - (v_end + slope * du))
        if resid <= tol:
            break
        if direction > 0:  # not on the line yet: enter the tracklet one point later
            lo += 1
        else:
            hi -= 1
    if resid > tol or hi - lo < 2:
        return -1.0, gap, lo, hi
    if not (gap <= 3 * step or hi - lo >= min(3.0 + gap / (10.0 * step), 8.0)):
        return -1.0, gap, lo, hi
    # and its direction: a scratch crossing the groove starts on the end line (at the
    # crossing) but leaves it at its own angle; the groove beyond runs on along the line
    k = min(hi - lo, TURN_POINTS)
    a = s0 + lo if direction > 0 else s0 + hi - k
    turn = max(abs(_line_of(U, V, a, a + k)[0] - slope) - TURN_SLACK, 0.0)
    return resid / tol + turn / TURN_TOLERANCE, gap, lo, hi


@_jit
def _best_join(cost: np.ndarray, gap: np.ndarray, step: float) -> int:
    """The option with the least misfit, a longer jump than the shortest one costing 0.5
    per 8 steps: its index."""
    gap_best = gap.min()
    best = 0
    best_c = np.inf
    for a in range(cost.size):
        c = cost[a] + 0.5 * (gap[a] - gap_best) / (8.0 * step)
        if c < best_c:
            best_c = c
            best = a
    return best


@_jit
def refine_corners(u: np.ndarray, v: np.ndarray, turn: np.ndarray, k: int, min_turn: float,
                   arm: int) -> tuple[np.ndarray, np.ndarray]:
    """(v, mask near a corner) of :func:`core.vision.groove._refine_corners` (compiled): per run
    of points turning more than ``min_turn`` (rad), at its sharpest point the ``k``
    points either side are replaced by the two arms' lines (``arm`` points each, at
    least 6) where they meet inside that zone."""
    n = u.size
    v = v.copy()
    near = np.zeros(n, np.bool_)
    i = 0
    while i < n:
        if turn[i] <= min_turn:
            i += 1
            continue
        j = i
        best = i
        while j < n and turn[j] > min_turn:
            if turn[j] > turn[best]:
                best = j
            j += 1
        c = best
        l0, l1 = max(c - k - arm, 0), c - k
        r0, r1 = c + k + 1, min(c + k + 1 + arm, n)
        if l1 - l0 >= 6 and r1 - r0 >= 6:
            ml, bl = _line_of(u, v, l0, l1)
            mr, br = _line_of(u, v, r0, r1)
            if abs(ml - mr) >= 1e-6:
                u_corner = (br - bl) / (ml - mr)
                z0, z1 = max(c - k, 0), min(c + k + 1, n)
                if u[z0] - 1 <= u_corner <= u[z1 - 1] + 1:
                    for a in range(z0, z1):
                        v[a] = ml * u[a] + bl if u[a] <= u_corner else mr * u[a] + br
                        near[a] = True
        i = j
    return v, near


@_jit
def _line_fit(u: np.ndarray, v: np.ndarray, idx: np.ndarray) -> tuple[float, float, float]:
    """Least-squares line v = slope·u + icpt through the points ``idx``: (slope, icpt,
    RMS residual)."""
    m = idx.size
    um = vm = 0.0
    for i in idx:
        um += u[i]
        vm += v[i]
    um /= m
    vm /= m
    sxx = sxy = 0.0
    for i in idx:
        sxx += (u[i] - um) ** 2
        sxy += (u[i] - um) * (v[i] - vm)
    slope = sxy / sxx if sxx > 0 else 0.0
    icpt = vm - slope * um
    r2 = 0.0
    for i in idx:
        r2 += (slope * u[i] + icpt - v[i]) ** 2
    return slope, icpt, np.sqrt(r2 / m)


@_jit
def repair_outliers(u: np.ndarray, v: np.ndarray, keep: np.ndarray, half: int, skip: int,
                    w0: np.ndarray, hat: np.ndarray, limit: float, row_lo: float,
                    row_hi: float) -> tuple[np.ndarray, np.ndarray]:
    """The outlier repair of ``core.vision.groove._curve`` (which documents
    it): each point of a uniformly spaced stretch against the quadratic through its
    neighbours at offsets ±(skip+1..half) (``w0``: the weights of its value at offset 0,
    ``hat``: of its values at the neighbours, both from the same least squares), then
    the end zones against a line through the measured points inside them. Returns the
    repaired v and the mask of the repaired points."""
    n = u.size
    bad = np.zeros(n, np.bool_)
    out = v.copy()
    if n < 2 * half + 1:
        return out, bad
    step = np.median(np.diff(u))
    nn = 2 * (half - skip)
    neigh = np.empty(nn)
    for i in range(half, n - half):
        if keep[i] or not abs((u[i + half] - u[i - half]) - 2 * half * step) < 1e-6 * step:
            continue
        m = 0
        for o in range(-half, half + 1):
            if abs(o) > skip:
                neigh[m] = v[i + o]
                m += 1
        pred = 0.0
        for a in range(nn):
            pred += neigh[a] * w0[a]
        r2 = 0.0
        for b in range(nn):
            fit = 0.0
            for a in range(nn):
                fit += neigh[a] * hat[a, b]
            r2 += (neigh[b] - fit) ** 2
        if np.sqrt(r2 / nn) < 0.35 and abs(v[i] - pred) > limit:
            bad[i] = True
            out[i] = pred
    # the first and last ``half`` points: a line through the 8 measured points just
    # inside the end zone (a scratch crossing at the image's edge can cover the zone)
    z = min(2 * half, n // 3)
    for side in range(2):
        ref = np.empty(8, np.int64)
        m = 0
        for t in range(n - z):
            i = z + t if side == 0 else n - z - 1 - t
            if not keep[i]:
                ref[m] = i
                m += 1
                if m == 8:
                    break
        if m < 5:
            continue
        slope, icpt, rms = _line_fit(u, out, ref[:m])
        if rms >= 0.35:
            continue
        for t in range(z):
            i = t if side == 0 else n - z + t
            if keep[i] or not (out[i] >= row_lo and out[i] <= row_hi):
                continue
            line = slope * u[i] + icpt
            if abs(out[i] - line) > limit:
                bad[i] = True
                out[i] = line
    return out, bad


@_jit
def tracklets(tid: np.ndarray, depth: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                         np.ndarray]:
    """The tracklets of :func:`link_tracks` (``tid`` n×k, −1: none; ``depth`` n×k) stored
    flat, by id and along the columns: (column index j and slot q of every point,
    start and size of each tracklet with ≥ 2 points, its strength Σ(1 − depth) and mean
    depth)."""
    n, k = tid.shape
    n_t = 0
    for j in range(n):
        for q in range(k):
            n_t = max(n_t, tid[j, q] + 1)
    count = np.zeros(n_t, np.int64)
    for j in range(n):
        for q in range(k):
            if tid[j, q] >= 0:
                count[tid[j, q]] += 1
    first = np.zeros(n_t + 1, np.int64)  # counting sort by id, stable along the columns
    for t in range(n_t):
        first[t + 1] = first[t] + count[t]
    fill = first[:n_t].copy()
    jj = np.empty(first[n_t], np.int64)
    qq = np.empty(first[n_t], np.int64)
    for j in range(n):
        for q in range(k):
            t = tid[j, q]
            if t >= 0:
                jj[fill[t]], qq[fill[t]] = j, q
                fill[t] += 1
    m = 0
    for t in range(n_t):
        m += count[t] >= 2
    start = np.empty(m, np.int64)
    size = np.empty(m, np.int64)
    strength = np.zeros(m)
    mean_depth = np.empty(m)
    r = 0
    for t in range(n_t):
        if count[t] < 2:
            continue
        start[r], size[r] = first[t], count[t]
        for i in range(first[t], first[t + 1]):
            strength[r] += 1.0 - depth[jj[i], qq[i]]
        mean_depth[r] = 1.0 - strength[r] / count[t]
        r += 1
    return jj, qq, start, size, strength, mean_depth


@_jit
def strongest_chain(seeds: np.ndarray, start: np.ndarray, size: np.ndarray,
                    depth: np.ndarray, J: np.ndarray, Q: np.ndarray, u: np.ndarray,
                    v: np.ndarray, cand_depth: np.ndarray, link_tol: float, step: float
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Of the chains grown from the tracklets ``seeds`` (:func:`grow_chain`; the flat
    points' columns ``J`` and slots ``Q`` into the candidates' rows ``v`` and depths
    ``cand_depth``, n×k, at columns ``u``), the strongest — Σ darkness (1 − depth) less 8
    per unit of the joins' misfit: the column indices and slots of its points in order
    along u."""
    m = J.size
    U = np.empty(m)
    V = np.empty(m)
    dark = np.empty(m)
    for i in range(m):
        U[i] = u[J[i]]
        V[i] = v[J[i], Q[i]]
        dark[i] = 1.0 - cand_depth[J[i], Q[i]]
    best = np.zeros(0, np.int64)
    best_s = -np.inf
    for a in seeds:
        ids, los, his, misfit = grow_chain(a, start, size, depth, J, U, V, link_tol, step)
        m = 0
        for p in range(ids.size):
            m += his[p] - los[p]
        flat = np.empty(m, np.int64)
        m = 0
        s = 0.0
        for p in range(ids.size):
            for i in range(start[ids[p]] + los[p], start[ids[p]] + his[p]):
                flat[m] = i
                s += dark[i]
                m += 1
        s -= 8.0 * misfit
        if s > best_s:
            best, best_s = flat, s
    js = np.empty(best.size, np.int64)
    qs = np.empty(best.size, np.int64)
    for i in range(best.size):
        js[i], qs[i] = J[best[i]], Q[best[i]]
    return js, qs


@_jit
def gradient(f: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``np.gradient(f, x)`` (≥ 2 points): second-order central differences inside (the
    uniform-spacing formula where every step of x is equal, as numpy chooses), first-
    order one-sided ones at the ends."""
    n = f.size
    out = np.empty(n)
    uniform = True
    for i in range(1, n - 1):
        if x[i + 1] - x[i] != x[1] - x[0]:
            uniform = False
            break
    for i in range(1, n - 1):
        if uniform:
            out[i] = (f[i + 1] - f[i - 1]) / (2.0 * (x[1] - x[0]))
        else:
            dx1, dx2 = x[i] - x[i - 1], x[i + 1] - x[i]
            a = -dx2 / (dx1 * (dx1 + dx2))
            b = (dx2 - dx1) / (dx1 * dx2)
            c = dx1 / (dx2 * (dx1 + dx2))
            out[i] = a * f[i - 1] + b * f[i] + c * f[i + 1]
    out[0] = (f[1] - f[0]) / (x[1] - x[0])
    out[n - 1] = (f[n - 1] - f[n - 2]) / (x[n - 1] - x[n - 2])
    return out


@_jit
def track_candidates(prof: np.ndarray, max_depth: float, min_base: float,
                     max_width_factor: float
                     ) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """The candidates that may form tracklets, from their profiles ``prof`` (n×k×8, the
    fields of :func:`core.vision._profile_kernels.profiles`): dark enough (depth ≤
    ``max_depth``) on lit metal (base ≥ ``min_base``) with a centre, and no wider than
    ``max_width_factor`` × the median half-darkness width of each column's darkest such
    candidate + 2 px (a scratch over the gap, a tack's rim across it). Returns (columns
    with a dark enough candidate, n×k usable mask, n×k rows with 0 where there is no
    centre, n×k depths with 1 where there is none)."""
    n, k = prof.shape[0], prof.shape[1]
    ok = np.zeros((n, k), np.bool_)
    v = np.zeros((n, k))
    depth = np.ones((n, k))
    widths = np.empty(n)
    n_dark = 0
    for j in range(n):
        best = -1
        best_d = np.inf
        for q in range(k):
            cen, d = prof[j, q, 0], prof[j, q, 1]
            if np.isfinite(cen):
                v[j, q] = cen
            if np.isfinite(d):
                depth[j, q] = d
            if d <= max_depth and prof[j, q, 5] >= min_base and np.isfinite(cen):
                ok[j, q] = True
                if d < best_d:
                    best, best_d = q, d
        if best >= 0:
            widths[n_dark] = prof[j, best, 2]
            n_dark += 1
    if n_dark == 0:
        return 0, ok, v, depth
    limit = max_width_factor * np.median(widths[:n_dark]) + 2.0
    for j in range(n):
        for q in range(k):
            if ok[j, q] and not prof[j, q, 2] <= limit:
                ok[j, q] = False
    return n_dark, ok, v, depth


@_jit
def corners(u: np.ndarray, v: np.ndarray, k: int, min_turn: float, arm: int
            ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`refine_corners` where the chain (``u``, ``v`` px, n) changes direction by
    more than ``min_turn`` (rad) between the chords ``k`` points back and ahead (0 near
    the ends): (v, mask near a corner); v unchanged where nothing turns."""
    n = u.size
    turn = np.zeros(n)
    sharp = False
    for i in range(k, n - k):
        back = np.arctan2(v[i] - v[i - k], u[i] - u[i - k])
        ahead = np.arctan2(v[i + k] - v[i], u[i + k] - u[i])
        turn[i] = abs(ahead - back)
        sharp |= turn[i] > min_turn
    if not sharp:
        return v.copy(), np.zeros(n, np.bool_)
    return refine_corners(u, v, turn, k, min_turn, arm)
