"""Statistical process control across parts: an individuals / moving-range (I-MR) chart
of one value per part (e.g. each part's median gap) and the process capability against
the specification's upper limit.

I chart: centre x̄, limits x̄ ± 2.66·MR̄; MR chart: centre MR̄, upper limit 3.267·MR̄
(the constants of n = 2: 3/d2 with d2 = 1.128, and D4 = 3.267). Capability: σ within
= MR̄ / 1.128, Cpk = (USL − x̄) / (3σ) — the one-sided index, since every limit of a
:class:`core.inspect.spec.JointSpec` is an upper one (a gap or step cannot be below 0
by definition). Fewer than two parts, or no spread between them, is a result with a
reason, not a number.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

D2 = 1.128
E2 = 3.0 / D2  # 2.66
D4 = 3.267


@dataclass(frozen=True)
class ControlChart:
    """``values`` K (one per part, in part order, mm), ``moving_range`` K−1, centre and
    control limits of both charts (mm), ``out_of_control`` K (a value beyond the I
    chart's limits), ``sigma_within`` (mm), ``usl_mm`` and ``cpk`` (None with
    ``reason`` when it cannot be computed)."""

    values: NDArray[np.float64]
    moving_range: NDArray[np.float64]
    mean: float
    ucl: float
    lcl: float
    mr_mean: float
    mr_ucl: float
    out_of_control: NDArray[np.bool_]
    sigma_within: float | None
    usl_mm: float | None
    cpk: float | None
    reason: str


def individuals_chart(values: ArrayLike, *, usl_mm: float | None = None) -> ControlChart:
    """The I-MR chart of ``values`` (K, mm; NaN dropped) and Cpk against ``usl_mm``."""
    x = np.asarray(values, float)
    x = x[np.isfinite(x)]
    if len(x) == 0:
        raise ValueError("values: no finite value")
    mr = np.abs(np.diff(x))
    mean = float(x.mean())
    mr_mean = float(mr.mean()) if len(mr) else 0.0
    ucl, lcl = mean + E2 * mr_mean, mean - E2 * mr_mean
    sigma = mr_mean / D2 if len(mr) else None
    cpk, reason = None, ""
    if len(x) < 2:
        reason = "one part: no spread to estimate (at least 2 needed)"
    elif not mr_mean > 0:
        reason = "no spread between the parts: σ is 0"
    elif usl_mm is None:
        reason = "no limit in the specification for this quantity"
    else:
        cpk = (usl_mm - mean) / (3.0 * mr_mean / D2)
        reason = f"Cpk from {len(x)} parts"
    out = (x > ucl) | (x < lcl) if mr_mean > 0 else np.zeros(len(x), bool)
    return ControlChart(x, mr, mean, ucl, lcl, mr_mean, D4 * mr_mean, out,
                        sigma if mr_mean > 0 else None, usl_mm, cpk, reason)
