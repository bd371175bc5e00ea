"""Compiled kernels of the improved groove detector: dark candidates per image column and
the profile across each. Private to :mod:`core.vision.groove`, which documents the method.

Numba loops: the image is read once in memory order for the candidates, then only the
few rows around each candidate (a few thousand pixels per frame).
"""

from __future__ import annotations

import numba
import numpy as np

_jit = numba.njit(cache=True, nogil=True)

#: per-candidate figures returned by :func:`profiles`, in this column order
FIELDS = ("centre", "depth", "fwhm", "integral", "asym", "base", "base_asym", "saturated")


@_jit
def _median(a: np.ndarray) -> float:
    """Median of a short buffer, sorted in place (insertion sort: no allocation)."""
    m = a.size
    if m == 0:
        return np.nan
    for i in range(1, m):
        x = a[i]
        k = i - 1
        while k >= 0 and a[k] > x:
            a[k + 1] = a[k]
            k -= 1
        a[k + 1] = x
    return 0.5 * (a[(m - 1) // 2] + a[m // 2])


@_jit
def profiles(image: np.ndarray, cols: np.ndarray, rows: np.ndarray, ratio: np.ndarray,
             row_step: int, base_gap: int, base_rows: int, window: int, full_scale: float,
             max_depth: float) -> np.ndarray:
    """The profile across each candidate (column ``cols[j]``, coarse row ``rows[j, q]``
    found among every ``row_step``-th row, refined to the darkest row between):
    n×k×8 float64 with, per :data:`FIELDS`,

    - ``centre``: sub-pixel row of the dark spot: centroid of the darkness in a window
      of the spot's own width centred on it (iterated, fractional edges), so that
      texture beside the gap does not pull it;
    - ``depth``: darkest pixel / local base; ``fwhm``: rows between the half-darkness
      crossings; ``integral``: Σ darkness (px: width × darkness) over the spot's own
      width plus 2 px either side (within ±``window`` rows);
    - ``asym``: |half-darkness midpoint − centroid| (px; 0 for a symmetric profile);
    - ``base``: mean of the bright bands' medians above and below (the local light),
      ``base_asym`` their relative difference, ``saturated`` the fraction of band pixels
      at full scale.

    Darkness is 1 − value / base(r), the base interpolated linearly between the two
    bands (so a brightness gradient across the gap — a glare edge — does not tilt it).
    NaN where the slot is unused, or where the spot is clearly not dark enough: its
    rough depth ``ratio`` (from :func:`dark_candidates`) above ``max_depth`` + 0.25, or
    its refined value over the brighter of the two pixels ``base_gap + base_rows // 2``
    rows away above ``max_depth`` + 0.15 (most texture candidates: no profile needed).
    """
    h = image.shape[0]
    n, k = rows.shape
    out = np.full((n, k, 8), np.nan)
    w = window
    d = np.zeros(2 * w + 1)
    up = np.zeros(base_rows)
    lo = np.zeros(base_rows)
    for j in range(n):
        c = cols[j]
        for q in range(k):
            r0 = rows[j, q]
            if r0 < 0 or ratio[j, q] > max_depth + 0.25:
                continue
            # full-resolution minimum among the rows between the coarse samples
            rmin = r0
            vmin = image[r0, c]
            for r in range(max(r0 - row_step + 1, 0), min(r0 + row_step, h)):
                if image[r, c] < vmin:
                    vmin = image[r, c]
                    rmin = r
            probe = base_gap + base_rows // 2
            lit = 1.0
            if rmin >= probe:
                lit = max(lit, float(image[rmin - probe, c]))
            if rmin + probe < h:
                lit = max(lit, float(image[rmin + probe, c]))
            if vmin > (max_depth + 0.15) * lit:
                continue
            nu = nl = 0
            sat = 0
            for t in range(base_rows):
                ru = rmin - base_gap - base_rows + t
                rl = rmin + base_gap + 1 + t
                if ru >= 0:
                    up[nu] = image[ru, c]
                    sat += image[ru, c] >= full_scale
                    nu += 1
                if rl < h:
                    lo[nl] = image[rl, c]
                    sat += image[rl, c] >= full_scale
                    nl += 1
            if nu == 0 and nl == 0:
                continue
            bu = _median(up[:nu]) if nu else _median(lo[:nl])
            bl = _median(lo[:nl]) if nl else bu
            bu = max(bu, 1.0)
            bl = max(bl, 1.0)
            cu = -(base_gap + 0.5 * (base_rows + 1))  # band centres, rows from rmin
            cl = -cu
            peak = 0.0
            for t in range(-w, w + 1):
                r = rmin + t
                if r < 0 or r >= h:
                    d[t + w] = 0.0
                    continue
                base = bu + (bl - bu) * (t - cu) / (cl - cu)
                dv = 1.0 - image[r, c] / base
                d[t + w] = dv
                if dv > peak:
                    peak = dv
            depth = 1.0 - d[w]
            # half-darkness crossings either side of the minimum
            half = 0.5 * peak
            xl = -w
            for t in range(0, w):
                a, b = d[w - t], d[w - t - 1]
                if b < half:
                    xl = -t - (a - half) / (a - b) if a != b else -t
                    break
            xr = w
            for t in range(0, w):
                a, b = d[w + t], d[w + t + 1]
                if b < half:
                    xr = t + (a - half) / (a - b) if a != b else t
                    break
            mid = 0.5 * (xl + xr)
            hw = max(0.5 * (xr - xl) + 1.0, 2.0)
            cen = mid
            for _ in range(3):
                sw = 0.0
                st = 0.0
                for t in range(-w, w + 1):
                    box = min(max(hw + 0.5 - abs(t - cen), 0.0), 1.0)
                    wt = max(d[t + w], 0.0) * box
                    sw += wt
                    st += wt * t
                if sw <= 0.0:
                    break
                cen = st / sw
            # the darkness integral over the gap's own width and its blur (texture and
            # specks farther out would add to it)
            own = 0.0
            for t in range(-w, w + 1):
                own += d[t + w] * min(max(hw + 2.5 - abs(t - cen), 0.0), 1.0)
            o = out[j, q]
            o[0] = rmin + cen
            o[1] = depth
            o[2] = xr - xl
            o[3] = own
            o[4] = abs(mid - cen)
            o[5] = 0.5 * (bu + bl)
            o[6] = abs(bu - bl) / max(bu, bl)
            o[7] = sat / max(nu + nl, 1)
    return out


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
        taken_q = np.zeros(k, np.bool_)
        taken_a = np.zeros(n_open, np.bool_)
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
def local_median(x: np.ndarray, half: int) -> np.ndarray:
    """Median of x over ±half neighbours (the ends use what they have)."""
    n = x.size
    out = np.empty(n)
    buf = np.empty(2 * half + 1)
    for i in range(n):
        lo, hi = max(i - half, 0), min(i + half + 1, n)
        m = hi - lo
        for k in range(m):
            buf[k] = x[lo + k]
        out[i] = _median(buf[:m])
    return out


@_jit
def _ramp(x: float, start: float, width: float) -> float:
    return min(max(1.0 - (x - start) / width, 0.0), 1.0)


@_jit
def confidence(fwhm: np.ndarray, integral: np.ndarray, depth: np.ndarray, asym: np.ndarray,
               base_asym: np.ndarray, half: int = 5) -> np.ndarray:
    """Per chain point, 0..1 (see :func:`core.vision.groove._confidence`): 1 up to 1.3× the
    reference half-darkness width, 1.35× the reference integral, 0.25 px asymmetry, 0.2
    shallower than the groove's median depth and 15 % light imbalance, falling linearly
    to 0 at 1.8×, 1.95×, 0.75 px, 0.5 and 45 %. The references: the narrower of the local
    (±``half`` points) and the whole chain's median."""
    n = fwhm.size
    out = np.zeros(n)
    if n == 0:
        return out
    med_w = _median(fwhm.copy())
    med_i = _median(integral.copy())
    med_d = _median(depth.copy())
    loc_w = local_median(fwhm, half)
    loc_i = local_median(integral, half)
    for i in range(n):
        rw = fwhm[i] / max(min(loc_w[i], med_w), 0.5)
        ri = integral[i] / max(min(loc_i[i], med_i), 0.2)
        out[i] = (_ramp(rw, 1.3, 0.5) * _ramp(ri, 1.35, 0.6) * _ramp(asym[i], 0.25, 0.5)
                  * _ramp(depth[i] - med_d, 0.2, 0.3) * _ramp(base_asym[i], 0.15, 0.3))
    return out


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
                s0 = start[t]
                lo, hi = 0, size[t]
                if direction > 0:
                    while lo < hi and J[s0 + lo] <= end_j:
                        lo += 1
                else:
                    while hi > lo and J[s0 + hi - 1] >= end_j:
                        hi -= 1
                if hi - lo < 2:
                    continue
                near = s0 + lo if direction > 0 else s0 + hi - 1
                du = U[near] - U[e]
                gap = abs(du)
                tol = link_tol + 0.04 * gap + 0.5 * np.sqrt(gap)
                resid = abs(V[near] - (v_end + slope * du))
                if resid > tol:
                    continue
                if not (gap <= 3 * step or hi - lo >= min(3.0 + gap / (10.0 * step), 8.0)):
                    continue
                o_cost[n_o] = resid / tol
                o_gap[n_o] = gap
                o_lo[n_o] = lo
                o_hi[n_o] = hi
                o_id[n_o] = t
                n_o += 1
            if n_o == 0:
                break
            gap_best = o_gap[:n_o].min()
            best = 0
            best_c = np.inf
            for a in range(n_o):
                cst = o_cost[a] + 0.5 * (o_gap[a] - gap_best) / (8.0 * step)
                if cst < best_c:
                    best_c = cst
                    best = a
            t = o_id[best]
            usable[t] = False
            misfit += o_cost[best]
            if direction > 0:
                r_id[n_r], r_lo[n_r], r_hi[n_r] = t, o_lo[best], o_hi[best]
                n_r += 1
            else:
                l_id[n_l], l_lo[n_l], l_hi[n_l] = t, o_lo[best], o_hi[best]
                n_l += 1
    n = n_l + n_r
    ids = np.empty(n, np.int64)
    los = np.empty(n, np.int64)
    his = np.empty(n, np.int64)
    for a in range(n_l):  # the left side, outermost first
        ids[a], los[a], his[a] = l_id[n_l - 1 - a], l_lo[n_l - 1 - a], l_hi[n_l - 1 - a]
    for a in range(n_r):
        ids[n_l + a], los[n_l + a], his[n_l + a] = r_id[a], r_lo[a], r_hi[a]
    return ids, los, his, misfit


@_jit
def bridge_runs(u: np.ndarray, v: np.ndarray, measured: np.ndarray, u_meas: np.ndarray,
                v_meas: np.ndarray, side: int) -> None:
    """In place: across each run of unmeasured points of ``v`` (at ``u``), a quadratic
    through up to ``side`` measurements (``u_meas``, ``v_meas``, increasing u) on either
    side, when there are at least 3 on each (see :func:`core.vision.groove._bridge`)."""
    n = u.size
    m = u_meas.size
    i = 0
    while i < n:
        if measured[i]:
            i += 1
            continue
        j = i
        while j < n and not measured[j]:
            j += 1
        # measurements before the run: those with u_meas < u[i]
        k = np.searchsorted(u_meas, u[i])
        lo, hi = max(k - side, 0), min(k + side, m)
        if k - lo >= 3 and hi - k >= 3:
            u0 = 0.0
            for a in range(lo, hi):
                u0 += u_meas[a]
            u0 /= hi - lo
            s0 = s1 = s2 = s3 = s4 = b0 = b1 = b2 = 0.0
            for a in range(lo, hi):
                t = u_meas[a] - u0
                t2 = t * t
                s0 += 1.0
                s1 += t
                s2 += t2
                s3 += t2 * t
                s4 += t2 * t2
                b0 += v_meas[a]
                b1 += t * v_meas[a]
                b2 += t2 * v_meas[a]
            m00 = s2 * s0 - s1 * s1
            m01 = s3 * s0 - s1 * s2
            m02 = s3 * s1 - s2 * s2
            det = s4 * m00 - s3 * m01 + s2 * m02
            if abs(det) > 1e-12 * max(s4 * s2 * s0, 1e-300):
                qa = (b2 * m00 - s3 * (b1 * s0 - s1 * b0) + s2 * (b1 * s1 - s2 * b0)) / det
                qb = (s4 * (b1 * s0 - s1 * b0) - b2 * m01 + s2 * (s3 * b0 - b1 * s2)) / det
                qc = (s4 * (s2 * b0 - s1 * b1) - s3 * (s3 * b0 - s1 * b2)
                      + s2 * (s3 * b1 - s2 * b2)) / det
                for r in range(i, j):
                    t = u[r] - u0
                    v[r] = (qa * t + qb) * t + qc
        i = j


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
