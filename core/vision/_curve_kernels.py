"""Compiled kernels of the improved groove detector's curve: which chain points are
measurements, and the curve through them (bridged, outliers repaired, trimmed, widths
across the groove). Private to :mod:`core.vision.groove`, which documents the method.

One call per frame each: the few hundred points of a chain in loops, where numpy's
dozens of small array operations cost more than the arithmetic.
"""

from __future__ import annotations

import numba
import numpy as np

from core.vision._chain_kernels import gradient, repair_outliers
from core.vision._fits import bridge_runs

_jit = numba.njit(cache=True, nogil=True)


@_jit
def measured_points(conf: np.ndarray, min_confidence: float) -> np.ndarray:
    """Which chain points (confidence ``conf``, n) are measurements: at least
    ``min_confidence``, and at least 0.8 beside a point below it (a blob's blurred
    edge). n bools."""
    n = conf.size
    out = np.zeros(n, np.bool_)
    for i in range(n):
        if not conf[i] >= min_confidence:
            continue
        beside = (i > 0 and not conf[i - 1] >= min_confidence) or (
            i < n - 1 and not conf[i + 1] >= min_confidence)
        out[i] = not beside or conf[i] >= 0.8
    return out


@_jit
def _bridge(u: np.ndarray, u_meas: np.ndarray, v_meas: np.ndarray, measured: np.ndarray,
            side: int) -> np.ndarray:
    """v at every ``u``: the measurements (``u_meas``, ``v_meas``) interpolated, and
    across each run of unmeasured points (``measured`` False) a quadratic through up to
    ``side`` measurements on either side (it follows a curve instead of its chord)."""
    v = np.interp(u, u_meas, v_meas)
    bridge_runs(u, v, measured, u_meas, v_meas, side)  # (only the unmeasured runs change)
    return v


@_jit
def curve(u_all: np.ndarray, js: np.ndarray, qs: np.ndarray, c_v: np.ndarray,
          measured: np.ndarray, kink: np.ndarray, prof: np.ndarray, conf: np.ndarray,
          half: int, skip: int, w0: np.ndarray, hat: np.ndarray, limit: float,
          row_lo: float, row_hi: float, side: int
          ) -> tuple[bool, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                     np.ndarray]:
    """The curve of :func:`core.vision.groove._curve` (which documents it) through the
    chain's points (sampled columns ``u_all`` px; the chain's column indices ``js`` and
    slots ``qs``, increasing along u; its rows ``c_v`` px, corners refined, ``kink`` at
    a corner; ``measured`` and confidence ``conf`` per point; ``prof`` the n×k×8
    profiles): the outlier repair of :func:`core.vision._chain_kernels.repair_outliers`
    with (``half``, ``skip``, ``w0``, ``hat``, ``limit`` px, rows ``row_lo``..``row_hi``),
    bridges of ``side`` measurements. Returns (False when no measurement is left, the
    span's column indices K, K×2 [u, v] px, K bridged, K widths px across, K depths, K
    confidences)."""
    n_all = u_all.size
    lo0, hi0 = js[0], js[-1] + 1
    ns = hi0 - lo0
    u_span = u_all[lo0:hi0].copy()
    meas_full = np.zeros(n_all, np.bool_)
    nm = 0
    for i in range(js.size):
        nm += measured[i]
    cu = np.empty(nm)
    cv = np.empty(nm)
    m = 0
    for i in range(js.size):
        if measured[i]:
            meas_full[js[i]] = True
            cu[m], cv[m] = u_all[js[i]], c_v[i]
            m += 1
    in_span = meas_full[lo0:hi0].copy()
    v_span = _bridge(u_span, cu, cv, in_span, side)
    keep = ~in_span
    for i in range(js.size):
        if kink[i]:
            keep[js[i] - lo0] = True
    v_span, repaired = repair_outliers(u_span, v_span, keep, half, skip, w0, hat, limit,
                                       row_lo, row_hi)
    first, last = -1, -1
    for i in range(ns):
        if repaired[i]:
            meas_full[lo0 + i] = False
        if meas_full[lo0 + i]:
            last = i
            if first < 0:
                first = i
    if first < 0:
        e = np.zeros(0)
        return False, np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros(0, np.bool_), e, e, e
    k = last + 1 - first
    span = np.arange(lo0 + first, lo0 + last + 1)
    u2 = u_span[first:last + 1].copy()
    m2 = meas_full[lo0 + first:lo0 + last + 1].copy()
    nm2 = 0
    for i in range(k):
        nm2 += m2[i]
    um = np.empty(nm2)
    vm = np.empty(nm2)
    m = 0
    for i in range(k):
        if m2[i]:
            um[m], vm[m] = u2[i], v_span[first + i]
            m += 1
    v2 = _bridge(u2, um, vm, m2, side)
    conf_full = np.zeros(n_all)
    width_col = np.full(n_all, np.nan)
    depth_col = np.full(n_all, np.nan)
    for i in range(js.size):
        o = prof[js[i], qs[i]]
        conf_full[js[i]] = conf[i]
        width_col[js[i]] = np.nan if o[7] > 0.2 else o[3]
        depth_col[js[i]] = o[1]
    slope = gradient(v2, u2) if k > 1 else np.zeros(1)
    pix = np.empty((k, 2))
    interp = np.empty(k, np.bool_)
    width = np.full(k, np.nan)
    depth = np.full(k, np.nan)
    cf = np.zeros(k)
    for i in range(k):
        pix[i, 0], pix[i, 1] = u2[i], v2[i]
        interp[i] = not m2[i]
        if m2[i]:
            c = span[i]
            width[i] = width_col[c] / np.sqrt(1.0 + slope[i] ** 2)
            depth[i] = depth_col[c]
            cf[i] = conf_full[c]
    return True, span, pix, interp, width, depth, cf
