"""Is the seam weldable as fitted up? A verdict per point and per seam against a
:class:`core.inspect.spec.JointSpec`.

Per point and per judged quantity (gap width, high-low step, offset): **not measured**
where the value is missing or the groove's confidence is below ``min_confidence`` (a
bridged point has confidence 0: it is never a pass); else the probability that the true
value exceeds the limit, P = 1 − Φ((limit − |value|) / σ) with the measurement's 1σ
uncertainty, and **pass** only when P ≤ ``risk`` (conformance shown, ISO 14253-1's way),
**fail** otherwise. A point fails when any quantity fails, is not measured when none fails
and one is not measured, and passes otherwise.

Per seam: **go** when no point fails and the coverage (points with every judged quantity
measured) is at least ``min_coverage``; a quantity the specification limits but the seam
has no data for is not judged, and the reason says so. The stretches out of window per
quantity (from–to mm along the seam, each end where the value interpolated linearly
between the last passing and the first failing point crosses the value at which P(exceed)
equals the risk — halfway to a neighbour that is not measured —, the worst value and the
limit), and min / median / p95 / max of each measured quantity.

Arrays: N points in seam order; ``s_mm`` N (along the seam), values N (mm, NaN
unmeasured), ``confidence`` N (0..1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.special import ndtr, ndtri

from core.inspect.spec import QUANTITIES, JointSpec, SpecError

PASS, FAIL, NOT_MEASURED = 0, 1, 2
STATES = ("pass", "fail", "not measured")


@dataclass(frozen=True)
class Uncertainty:
    """1σ of each measured quantity (mm)."""

    gap_mm: float = 0.005
    step_mm: float = 0.015
    offset_mm: float = 0.01

    def of(self, quantity: str) -> float:
        return float(getattr(self, f"{quantity}_mm"))


@dataclass(frozen=True)
class QuantityVerdict:
    """One quantity along the seam: its ``limit_mm``, ``value_mm`` N, ``p_exceed`` N (NaN
    not measured) and ``state`` N (:data:`PASS`, :data:`FAIL`, :data:`NOT_MEASURED`)."""

    quantity: str
    limit_mm: float
    sigma_mm: float
    value_mm: NDArray[np.float64]
    p_exceed: NDArray[np.float64]
    state: NDArray[np.int8]


@dataclass(frozen=True)
class OutOfWindow:
    """A stretch where ``quantity`` fails: ``from_mm``–``to_mm`` along the seam, the worst
    |value| (mm) and the limit (mm)."""

    quantity: str
    from_mm: float
    to_mm: float
    worst_mm: float
    limit_mm: float


@dataclass(frozen=True)
class SeamVerdict:
    """The seam's verdict (see the module): ``go`` with its ``reason``, per point
    ``state`` N, ``coverage_pct``, per quantity its :class:`QuantityVerdict`, the
    stretches out of window and the statistics (quantity → min, median, p95, max of the
    measured values; None when none is)."""

    go: bool
    reason: str
    s_mm: NDArray[np.float64]
    state: NDArray[np.int8]
    coverage_pct: float
    quantities: tuple[QuantityVerdict, ...]
    stretches: tuple[OutOfWindow, ...]
    stats: dict[str, tuple[float, float, float, float] | None]
    #: quantities the specification limits but the seam has no data for (not judged)
    unjudged: tuple[str, ...] = ()


def _runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """[a, b) index ranges where ``mask`` is True."""
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(np.int8), 0]))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def _edge(s: NDArray, v: NDArray, inside_ok: int, failing: int, threshold: float) -> float:
    """Where a stretch ends between a passing point and a failing one: where the
    linearly interpolated value crosses ``threshold`` (the value at which P(exceed)
    equals the risk); halfway when the other point is not measured."""
    a, b = float(v[inside_ok]), float(v[failing])
    sa, sb = float(s[inside_ok]), float(s[failing])
    if not (np.isfinite(a) and np.isfinite(b)) or b == a:
        return (sa + sb) / 2
    f = min(max((threshold - a) / (b - a), 0.0), 1.0)
    return sa + f * (sb - sa)


def inspect_seam(s_mm: NDArray, *, spec: JointSpec, gap_mm: NDArray | None = None,
                 step_mm: NDArray | None = None, offset_mm: NDArray | None = None,
                 confidence: NDArray | None = None, sigma: Uncertainty | None = None,
                 min_confidence: float = 0.5, risk: float = 0.05,
                 min_coverage_pct: float = 95.0) -> SeamVerdict:
    """The verdict of a seam's measurements against ``spec`` (see the module)."""
    s = np.asarray(s_mm, float)
    n = len(s)
    if n == 0:
        raise SpecError("seam: no points")
    if not 0 < risk < 0.5:
        raise SpecError("risk: must be within (0, 0.5)")
    sigma = sigma or Uncertainty()
    conf = np.ones(n) if confidence is None else np.asarray(confidence, float)
    given = {"gap": gap_mm, "step": step_mm, "offset": offset_mm}
    quantities, unjudged = [], []
    for q in QUANTITIES:
        limit = spec.limit_mm(q)
        if limit is None:
            continue
        raw = given[q]
        if raw is None:  # the specification limits it, the seam has no such data
            unjudged.append(q)
            continue
        v = np.abs(np.asarray(raw, float))
        if len(v) != n or len(conf) != n:
            raise SpecError(f"{q}: {len(v)} values for {n} points")
        measured = np.isfinite(v) & (conf >= min_confidence)
        sd = sigma.of(q)
        p = np.where(measured, 1.0 - ndtr((limit - np.where(measured, v, 0.0)) / sd), np.nan)
        state = np.where(~measured, NOT_MEASURED, np.where(p <= risk, PASS, FAIL))
        quantities.append(QuantityVerdict(q, limit, sd, np.where(measured, v, np.nan), p,
                                          state.astype(np.int8)))
    if not quantities:
        raise SpecError("seam: none of the quantities the specification limits ("
                        + ", ".join(unjudged) + ") is given")
    states = np.array([qv.state for qv in quantities])
    point = np.where((states == FAIL).any(axis=0), FAIL,
                     np.where((states == NOT_MEASURED).any(axis=0), NOT_MEASURED, PASS))
    coverage = 100.0 * float(np.mean((states != NOT_MEASURED).all(axis=0)))
    stretches = []
    z = float(ndtri(1.0 - risk))
    for qv in quantities:
        threshold = qv.limit_mm - z * qv.sigma_mm  # where P(exceed) reaches the risk
        for a, b in _runs(qv.state == FAIL):
            lo = s[a] if a == 0 else _edge(s, qv.value_mm, a - 1, a, threshold)
            hi = s[b - 1] if b == n else _edge(s, qv.value_mm, b, b - 1, threshold)
            stretches.append(OutOfWindow(qv.quantity, round(float(lo), 3), round(float(hi), 3),
                                         round(float(np.nanmax(qv.value_mm[a:b])), 5),
                                         round(qv.limit_mm, 5)))
    stretches.sort(key=lambda w: (w.from_mm, w.quantity))
    stats: dict[str, tuple[float, float, float, float] | None] = {}
    for qv in quantities:
        m = qv.value_mm[np.isfinite(qv.value_mm)]
        stats[qv.quantity] = None if not len(m) else tuple(
            round(float(x), 5) for x in (m.min(), np.median(m), np.percentile(m, 95),
                                         m.max()))  # type: ignore[assignment]
    failing = int(np.count_nonzero(point == FAIL))
    if failing:
        go, reason = False, (f"{len(stretches)} stretch(es) out of window "
                             f"({', '.join(sorted({w.quantity for w in stretches}))})")
    elif coverage < min_coverage_pct:
        go, reason = False, (f"only {coverage:.1f} % of the seam measured (at least "
                             f"{min_coverage_pct:g} % needed)")
    else:
        go, reason = True, f"every measured point within the limits ({coverage:.1f} % measured)"
    if unjudged:
        reason += f"; not judged (no data): {', '.join(unjudged)}"
    return SeamVerdict(go=go, reason=reason, s_mm=s, state=point.astype(np.int8),
                       coverage_pct=round(coverage, 3), quantities=tuple(quantities),
                       stretches=tuple(stretches), stats=stats, unjudged=tuple(unjudged))
