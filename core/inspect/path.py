"""A taught path's verdict: :func:`core.inspect.verdict.inspect_seam` on the path's own
columns (gap width, high-low step, groove confidence) along its arc length, and — when a
reference path is given (the CAD path or a taught reference) — the seam's offset from it
(the existing comparison, :func:`core.teach.compare.compare_paths`): what the beam
following the reference would miss the seam by, and the straightness figures."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from core.formats.pathfile import ProcessedPath
from core.inspect.spec import JointSpec
from core.inspect.verdict import SeamVerdict, Uncertainty, inspect_seam
from core.teach.compare import Comparison, compare_paths


@dataclass(frozen=True)
class PathInspection:
    """``verdict`` of the path (its ``s_mm`` M: arc length from the first point, mm),
    ``p_work`` M×3 (workpiece frame, mm), ``confidence`` M (the groove's, 0..1), and
    ``straightness`` — the comparison with the reference (None without one)."""

    verdict: SeamVerdict
    p_work: NDArray[np.float64]
    confidence: NDArray[np.float64]
    straightness: Comparison | None


def arc_length_mm(p: NDArray[np.float64]) -> NDArray[np.float64]:
    """Cumulative length along the polyline ``p`` (M×3 mm), 0 at the first point (M)."""
    if len(p) < 2:
        return np.zeros(len(p))
    return np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))]


def inspect_path(path: ProcessedPath, *, spec: JointSpec,
                 reference: NDArray[np.float64] | None = None,
                 sigma: Uncertainty | None = None, min_confidence: float = 0.5,
                 risk: float = 0.05, min_coverage_pct: float = 95.0) -> PathInspection:
    """The verdict of ``path`` against ``spec`` (see :mod:`core.inspect.verdict`).

    Parameters
    ----------
    path : ProcessedPath
        The taught path: ``p`` (N, 3) mm in the workpiece frame, ``width`` and ``step``
        (N,) mm (NaN where not measured), ``confidence`` (N,) 0..1.
    spec : JointSpec
        The limits judged (gap, step, offset; mm).
    reference : (M, 3) float, optional
        The reference (CAD) seam in the workpiece frame, mm, M ≥ 2: gives the offset
        (each point's distance to the reference polyline).
    sigma : Uncertainty, optional
        1σ of each quantity, mm (default: the constants the report names).
    min_confidence : float
        Points below this confidence are not judged.
    risk : float
        A point passes only where the probability that the true value exceeds the limit
        is at most this.
    min_coverage_pct : float
        The share of the seam that must be judged for a verdict, %.

    Returns
    -------
    PathInspection
        The verdict per quantity (out-of-window stretches by arc length, mm), the points
        and confidences judged and, with a reference, the comparison. A path with no
        measured width or step has those quantities unjudged (the reason says so).
    """
    p = np.asarray(path.p, float)
    m = len(p)
    conf = path.confidence if len(path.confidence) == m else np.ones(m)
    step = path.step if len(path.step) == m else np.full(m, np.nan)
    straight = None
    offset = None
    if reference is not None and m:
        straight = compare_paths(np.asarray(reference, float), p)
        offset = straight.deviation_mm
    width = np.asarray(path.width, float)
    verdict = inspect_seam(
        arc_length_mm(p), spec=spec,
        gap_mm=width if np.isfinite(width).any() else None,
        step_mm=step if np.isfinite(step).any() else None, offset_mm=offset,
        confidence=conf, sigma=sigma, min_confidence=min_confidence, risk=risk,
        min_coverage_pct=min_coverage_pct)
    return PathInspection(verdict, p, conf, straight)
