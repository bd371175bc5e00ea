"""Compiled kernels of the improved groove detector's profiles: the profile across each
dark candidate of an image column (depth, width, symmetry, centre, the local light), a
running median, the confidence of a measured point. Private to
:mod:`core.vision.groove`, which documents the method.

Numba loops: only the few rows around each candidate are read (a few thousand pixels
per frame), those of the candidates two columns ahead prefetched while a column's are
measured (each is a cache line of its own, mostly of rows the column scan did not read).
"""

from __future__ import annotations

import numba
import numpy as np

from core.vision._prefetch import prefetch

_jit = numba.njit(cache=True, nogil=True)
#: the profile's steps, inlined into it (no call, no reference counting of the arrays
#: per candidate)
_step = numba.njit(cache=True, nogil=True, inline="always")

#: per-candidate figures returned by :func:`profiles`, in this column order
FIELDS = ("centre", "depth", "fwhm", "integral", "asym", "base", "base_asym", "saturated")


@_step
def _median12(a: np.ndarray) -> float:
    """Median of 12 values by a sorting network (39 comparators in 9 layers; its middle
    outputs are right for every 0-1 input, hence for every input — tested): branch-free,
    where a sort's unpredictable branches cost more than reading the bands."""
    x0, x1, x2, x3, x4, x5, x6, x7, x8, x9, x10, x11 = (a[0], a[1], a[2], a[3], a[4], a[5],
                                                         a[6], a[7], a[8], a[9], a[10], a[11])
    x0, x8 = min(x0, x8), max(x0, x8)
    x1, x7 = min(x1, x7), max(x1, x7)
    x2, x6 = min(x2, x6), max(x2, x6)
    x3, x11 = min(x3, x11), max(x3, x11)
    x4, x10 = min(x4, x10), max(x4, x10)
    x5, x9 = min(x5, x9), max(x5, x9)
    x0, x1 = min(x0, x1), max(x0, x1)
    x2, x5 = min(x2, x5), max(x2, x5)
    x3, x4 = min(x3, x4), max(x3, x4)
    x6, x9 = min(x6, x9), max(x6, x9)
    x7, x8 = min(x7, x8), max(x7, x8)
    x10, x11 = min(x10, x11), max(x10, x11)
    x0, x2 = min(x0, x2), max(x0, x2)
    x1, x6 = min(x1, x6), max(x1, x6)
    x5, x10 = min(x5, x10), max(x5, x10)
    x9, x11 = min(x9, x11), max(x9, x11)
    x0, x3 = min(x0, x3), max(x0, x3)
    x1, x2 = min(x1, x2), max(x1, x2)
    x4, x6 = min(x4, x6), max(x4, x6)
    x5, x7 = min(x5, x7), max(x5, x7)
    x8, x11 = min(x8, x11), max(x8, x11)
    x9, x10 = min(x9, x10), max(x9, x10)
    x1, x4 = min(x1, x4), max(x1, x4)
    x3, x5 = min(x3, x5), max(x3, x5)
    x6, x8 = min(x6, x8), max(x6, x8)
    x7, x10 = min(x7, x10), max(x7, x10)
    x1, x3 = min(x1, x3), max(x1, x3)
    x2, x5 = min(x2, x5), max(x2, x5)
    x6, x9 = min(x6, x9), max(x6, x9)
    x8, x10 = min(x8, x10), max(x8, x10)
    x2, x3 = min(x2, x3), max(x2, x3)
    x4, x5 = min(x4, x5), max(x4, x5)
    x6, x7 = min(x6, x7), max(x6, x7)
    x8, x9 = min(x8, x9), max(x8, x9)
    x4, x6 = min(x4, x6), max(x4, x6)
    x5, x7 = min(x5, x7), max(x5, x7)
    x3, x4 = min(x3, x4), max(x3, x4)
    x5, x6 = min(x5, x6), max(x5, x6)
    x7, x8 = min(x7, x8), max(x7, x8)
    return 0.5 * (x5 + x6)


@_step
def _median(a: np.ndarray) -> float:
    """Median of a short buffer (12 values by :func:`_median12`, others sorted in place
    by insertion sort: no allocation)."""
    m = a.size
    if m == 0:
        return np.nan
    if m == 12:
        return _median12(a)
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
    NaN where the slot is unused, or where the spot is not dark enough: its rough depth
    ``ratio`` (from :func:`dark_candidates`) above ``max_depth`` + 0.25, its refined
    value over the brighter of the two pixels ``base_gap + base_rows // 2`` rows away
    above ``max_depth`` + 0.15, or its depth against the bands above ``max_depth`` (most
    texture candidates: no profile needed).
    """
    n, k = rows.shape
    out = np.full((n, k, 8), np.nan)
    w = window
    d = np.zeros(2 * w + 1)
    up = np.zeros(base_rows)
    lo = np.zeros(base_rows)
    probe = base_gap + base_rows // 2
    reach = base_gap + base_rows + row_step  # the rows a profile may read, either side
    for j in range(n):
        c = cols[j]
        if j + 2 < n:
            _prefetch_column(image, cols[j + 2], rows[j + 2], ratio[j + 2],
                             max_depth + 0.25, reach)
        for q in range(k):
            r0 = rows[j, q]
            if r0 < 0 or ratio[j, q] > max_depth + 0.25:
                continue
            rmin, vmin = _darkest_row(image, c, r0, row_step)
            if vmin > (max_depth + 0.15) * _lit_beside(image, c, rmin, probe):
                continue
            nu, nl, sat = _bands(image, c, rmin, base_gap, full_scale, up, lo)
            if nu == 0 and nl == 0:
                continue
            bu = _median(up[:nu]) if nu else _median(lo[:nl])
            bl = _median(lo[:nl]) if nl else bu
            bu = max(bu, 1.0)
            bl = max(bl, 1.0)
            cu = -(base_gap + 0.5 * (base_rows + 1))
            # the depth as _darkness gives it: a spot not dark enough is no candidate
            # (nothing downstream reads its figures; most texture spots end here)
            if 1.0 - (1.0 - vmin / (bu + (bl - bu) * (0 - cu) / (-cu - cu))) > max_depth:
                continue
            peak = _darkness(image, c, rmin, bu, bl, cu, d)
            xl, xr = _half_crossings(d, w, 0.5 * peak)
            mid = 0.5 * (xl + xr)
            hw = max(0.5 * (xr - xl) + 1.0, 2.0)
            cen = _centroid(d, w, hw, mid)
            o = out[j, q]
            o[0] = rmin + cen
            o[1] = 1.0 - d[w]
            o[2] = xr - xl
            o[3] = _own_darkness(d, w, hw, cen)
            o[4] = abs(mid - cen)
            o[5] = 0.5 * (bu + bl)
            o[6] = abs(bu - bl) / max(bu, bl)
            o[7] = sat / max(nu + nl, 1)
    return out


@_step
def _prefetch_column(image: np.ndarray, c: int, rows: np.ndarray, ratio: np.ndarray,
                     max_ratio: float, reach: int) -> None:
    """Prefetch the rows within ``reach`` of each candidate of column ``c`` that will be
    measured (``rows`` k, −1 unused; ``ratio`` k, above ``max_ratio``: skipped)."""
    h = image.shape[0]
    for q in range(rows.size):
        r0 = rows[q]
        if r0 < 0 or ratio[q] > max_ratio:
            continue
        for r in range(max(r0 - reach, 0), min(r0 + reach + 1, h)):
            prefetch(image[r], c)


@_step
def _darkest_row(image: np.ndarray, c: int, r0: int, row_step: int) -> tuple[int, float]:
    """The full-resolution minimum of column ``c`` among the rows between the coarse
    samples around ``r0``: (its row, its value)."""
    h = image.shape[0]
    rmin = r0
    vmin = image[r0, c]
    for r in range(max(r0 - row_step + 1, 0), min(r0 + row_step, h)):
        if image[r, c] < vmin:
            vmin = image[r, c]
            rmin = r
    return rmin, float(vmin)


@_step
def _lit_beside(image: np.ndarray, c: int, rmin: int, probe: int) -> float:
    """The brighter of the two pixels ``probe`` rows either side of ``rmin`` (≥ 1)."""
    h = image.shape[0]
    lit = 1.0
    if rmin >= probe:
        lit = max(lit, float(image[rmin - probe, c]))
    if rmin + probe < h:
        lit = max(lit, float(image[rmin + probe, c]))
    return lit


@_step
def _bands(image: np.ndarray, c: int, rmin: int, base_gap: int, full_scale: float,
           up: np.ndarray, lo: np.ndarray) -> tuple[int, int, int]:
    """The bright bands above (into ``up``) and below (``lo``) the spot, ``base_gap``
    rows away and ``up.size`` rows each: (rows above, rows below, pixels at full
    scale)."""
    h = image.shape[0]
    base_rows = up.size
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
    return nu, nl, sat


@_step
def _darkness(image: np.ndarray, c: int, rmin: int, bu: float, bl: float, cu: float,
              d: np.ndarray) -> float:
    """Darkness 1 − value / base(r) into ``d`` (rows rmin ± w, w = d.size // 2; 0 outside
    the image), the base interpolated between the bands' levels ``bu`` (centred ``cu``
    rows from ``rmin``) and ``bl`` (at −cu); its peak."""
    h = image.shape[0]
    w = d.size // 2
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
    return peak


@_step
def _half_crossings(d: np.ndarray, w: int, half: float) -> tuple[float, float]:
    """Where the darkness crosses ``half`` either side of the minimum (rows, interpolated;
    ±w when it does not)."""
    xl = float(-w)
    for t in range(0, w):
        a, b = d[w - t], d[w - t - 1]
        if b < half:
            xl = -t - (a - half) / (a - b) if a != b else float(-t)
            break
    xr = float(w)
    for t in range(0, w):
        a, b = d[w + t], d[w + t + 1]
        if b < half:
            xr = t + (a - half) / (a - b) if a != b else float(t)
            break
    return xl, xr


@_step
def _centroid(d: np.ndarray, w: int, hw: float, start: float) -> float:
    """The centroid of the darkness in a window of half-width ``hw`` (fractional edges),
    re-centred on it three times from ``start``: rows from the minimum."""
    cen = start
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
    return cen


@_step
def _own_darkness(d: np.ndarray, w: int, hw: float, cen: float) -> float:
    """The darkness integral over the gap's own width and its blur (2 px either side;
    texture and specks farther out would add to it)."""
    own = 0.0
    for t in range(-w, w + 1):
        own += d[t + w] * min(max(hw + 2.5 - abs(t - cen), 0.0), 1.0)
    return own


@_jit
def local_median(x: np.ndarray, half: int) -> np.ndarray:
    """Median of x over ±half neighbours (the ends use what they have): a sorted window
    slid along x, one value out and one in per step."""
    n = x.size
    out = np.empty(n)
    buf = np.empty(2 * half + 1)
    m = 0
    for i in range(min(half, n)):  # the first window, but for its last value
        m = _insert(buf, m, x[i])
    for i in range(n):
        if i + half < n:
            m = _insert(buf, m, x[i + half])
        if i - half - 1 >= 0:
            m = _remove(buf, m, x[i - half - 1])
        out[i] = 0.5 * (buf[(m - 1) // 2] + buf[m // 2])
    return out


@_jit
def _insert(buf: np.ndarray, m: int, y: float) -> int:
    k = m - 1
    while k >= 0 and buf[k] > y:
        buf[k + 1] = buf[k]
        k -= 1
    buf[k + 1] = y
    return m + 1


@_jit
def _remove(buf: np.ndarray, m: int, y: float) -> int:
    k = 0
    while k < m - 1 and buf[k] != y:
        k += 1
    for t in range(k, m - 1):
        buf[t] = buf[t + 1]
    return m - 1


@_jit
def _ramp(x: float, start: float, width: float) -> float:
    return min(max(1.0 - (x - start) / width, 0.0), 1.0)


@_jit
def confidence(fwhm: np.ndarray, integral: np.ndarray, depth: np.ndarray, asym: np.ndarray,
               base_asym: np.ndarray, half: int = 5) -> np.ndarray:
    """Per chain point, 0..1 (0 where a figure is NaN; see
    :func:`core.vision.groove._confidence`): 1 up to 1.3× the reference half-darkness
    width, 1.35× the reference integral, 0.25 px asymmetry, 0.2 shallower than the
    groove's median depth and 15 % light imbalance, falling linearly to 0 at 1.8×,
    1.95×, 0.75 px, 0.5 and 45 %. The references: the narrower of the local (±``half``
    points) and the whole chain's median."""
    n = fwhm.size
    out = np.zeros(n)
    if n == 0:
        return out
    med_w = np.median(fwhm)
    med_i = np.median(integral)
    med_d = np.median(depth)
    loc_w = local_median(fwhm, half)
    loc_i = local_median(integral, half)
    for i in range(n):
        rw = fwhm[i] / max(min(loc_w[i], med_w), 0.5)
        ri = integral[i] / max(min(loc_i[i], med_i), 0.2)
        out[i] = (_ramp(rw, 1.3, 0.5) * _ramp(ri, 1.35, 0.6) * _ramp(asym[i], 0.25, 0.5)
                  * _ramp(depth[i] - med_d, 0.2, 0.3) * _ramp(base_asym[i], 0.15, 0.3))
        if out[i] != out[i]:
            out[i] = 0.0  # a NaN figure: no confidence
    return out


@_jit
def chain_confidence(prof: np.ndarray, js: np.ndarray, qs: np.ndarray) -> np.ndarray:
    """:func:`confidence` of the chain's points (column ``js[i]``, slot ``qs[i]`` of the
    n×k×8 profiles ``prof``)."""
    m = js.size
    f = np.empty((5, m))
    for i in range(m):
        o = prof[js[i], qs[i]]
        f[0, i], f[1, i], f[2, i], f[3, i], f[4, i] = o[2], o[3], o[1], o[4], o[6]
    return confidence(f[0], f[1], f[2], f[3], f[4])
