"""What both the PDF's and the HTML's figures draw, taken once from the report."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from backend.schemas.inspection import InspectionReport, Stretch

STATE_COLOURS = {"pass": "#2e9e44", "fail": "#d62f2f", "not measured": "#9a9a9a"}
LABELS = {"gap": "gap width (mm)", "step": "high-low step (mm)",
          "offset": "offset from the reference (mm)"}


@dataclass(frozen=True)
class Profile:
    """One quantity along the seam: ``s_mm`` M, ``value_mm`` M (NaN not measured),
    ``limit_mm`` (None: not limited)."""

    quantity: str
    s_mm: NDArray[np.float64]
    value_mm: NDArray[np.float64]
    limit_mm: float | None


def profiles(report: InspectionReport) -> list[Profile]:
    """Gap and step (and offset when measured), those with any value."""
    pts = report.points
    s = np.asarray(pts.s_mm, float)
    out = []
    for q, col in (("gap", pts.gap_mm), ("step", pts.step_mm), ("offset", pts.offset_mm)):
        v = np.array([np.nan if x is None else x for x in col], float)
        if np.isfinite(v).any():
            out.append(Profile(q, s, v, report.limits_mm.get(q)))
    return out


def top_view(report: InspectionReport) -> dict[str, NDArray[np.float64]]:
    """The seam from above (workpiece x, y in mm), its points by verdict state."""
    p = np.asarray(report.points.p_work, float).reshape(-1, 3)
    state = np.asarray(report.points.state)
    return {k: p[state == k, :2] for k in STATE_COLOURS}


#: the most out-of-window spans a figure draws per quantity, and the most stretches a
#: report's table lists (the CSV and JSON reports keep every point and every stretch)
MAX_DRAWN_SPANS, MAX_LISTED_STRETCHES = 200, 100
#: the most points a figure draws per line or per verdict state (a 200 000-point seam is
#: drawn as its min/max envelope: every excursion stays visible)
MAX_DRAWN_POINTS = 4000


def spans(report: InspectionReport, quantity: str, most: int = MAX_DRAWN_SPANS
          ) -> list[tuple[float, float]]:
    """The out-of-window stretches of ``quantity`` as at most ``most`` spans (from, to in
    mm along the seam): where there are more, the closest neighbours are merged, so the
    spans cover every stretch (and the little between merged ones)."""
    ws = sorted((w.from_mm, w.to_mm) for w in report.stretches if w.quantity == quantity)
    if len(ws) <= most:
        return ws
    a = np.array(ws, float)
    gaps = a[1:, 0] - a[:-1, 1]
    # keep the (most - 1) widest gaps as breaks; merge across every other one
    breaks = np.sort(np.argsort(gaps, kind="stable")[len(gaps) - (most - 1):])
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks, [len(a) - 1]])
    return [(float(a[s, 0]), float(a[s:e + 1, 1].max())) for s, e in zip(starts, ends,
                                                                         strict=True)]


def listed_stretches(report: InspectionReport, most: int = MAX_LISTED_STRETCHES
                     ) -> tuple[list[Stretch], int]:
    """The stretches a table lists — all, or the ``most`` worst (by how far past the limit,
    relative to it), in order along the seam — and how many are left out."""
    ws = report.stretches
    if len(ws) <= most:
        return list(ws), 0
    def excess(w: Stretch) -> float:
        return abs(w.worst_mm - w.limit_mm) / max(abs(w.limit_mm), 1e-9)
    worst = sorted(ws, key=excess, reverse=True)[:most]
    return sorted(worst, key=lambda w: (w.from_mm, w.quantity)), len(ws) - most


def envelope(x: NDArray[np.float64], y: NDArray[np.float64], most: int = MAX_DRAWN_POINTS
             ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A line of M points as at most ~``most``: per bucket of consecutive points its
    minimum and its maximum, in order (NaN, not measured, kept as a break where a bucket
    has no value). The line as it is when it is short enough."""
    n = len(x)
    if n <= most:
        return x, y
    buckets = max(1, most // 2)
    edges = np.linspace(0, n, buckets + 1).astype(int)
    xs, ys = [], []
    for lo, hi in itertools.pairwise(edges):
        seg = y[lo:hi]
        ok = np.flatnonzero(np.isfinite(seg))
        if not len(ok):
            xs.append(x[lo])
            ys.append(np.nan)
            continue
        i, j = lo + ok[np.argmin(seg[ok])], lo + ok[np.argmax(seg[ok])]
        for k in sorted({int(i), int(j)}):
            xs.append(x[k])
            ys.append(y[k])
    return np.asarray(xs, float), np.asarray(ys, float)


def thinned(xy: NDArray[np.float64], most: int = MAX_DRAWN_POINTS) -> NDArray[np.float64]:
    """At most ``most`` of the N×2 points, evenly along their order (a scatter's dots)."""
    if len(xy) <= most:
        return xy
    return xy[np.linspace(0, len(xy) - 1, most).astype(int)]
