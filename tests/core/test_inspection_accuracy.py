"""The accuracy that backs the verdict, on the held-out seed of the shared runs (7; the
README's figures are of seeds 20–22): the bench's measurement (``bench/inspection.py``,
against the twin's truth) must stay within 1.5× of each figure the README states, and the
verdict's default uncertainty must cover what the bench measured."""

from __future__ import annotations

import importlib.util
import json
import sys
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from core.inspect import Uncertainty
from tests.conftest import HELD_OUT_SEED

BENCH = Path(__file__).resolve().parents[2] / "bench"
RESULTS = json.loads((BENCH / "results" / "inspection.json").read_text())


@cache
def _bench():
    spec = importlib.util.spec_from_file_location("inspection_bench", BENCH / "inspection.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(BENCH))
    try:
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(BENCH))
    return module


def _figure(case: str, key: str, how: str = "rms") -> float:
    x = np.array([r[key] for r in RESULTS["rows"] if r["case"] == case], float)
    return float(np.sqrt(np.mean(x**2)) if how == "rms" else x.max() if how == "max"
                 else np.median(x))


@pytest.mark.parametrize("case", ["closing gap", "high-low"])
def test_the_held_out_seed_stays_within_the_readmes_figures(case):
    r = _bench().run(case, HELD_OUT_SEED)
    assert r["gap_rms_mm"] <= 1.5 * _figure(case, "gap_rms_mm"), r
    assert r["gap_worst_mm"] <= 1.5 * _figure(case, "gap_worst_mm", "max"), r
    if case == "closing gap":
        assert r["false_step_median_mm"] <= 1.5 * _figure(case, "false_step_median_mm",
                                                          "median"), r
    else:
        assert r["step_rms_mm"] <= 1.5 * _figure(case, "step_rms_mm"), r
    # the stretches: as many as the truth's, their ends within 1 mm (the bound;
    # the README's figure is 0.3 mm on the closing gap)
    assert r["stretches"] == r["true_stretches"] and r["stretch_end_mm"] <= 1.0, r
    assert r["verdict"] == r["true_verdict"]


def test_the_default_uncertainty_covers_the_measured_error():
    """P(exceed) uses 1σ of each quantity: the defaults are at least the RMS error the
    bench measures (the gap on both joints, the step on the high-low one) —
    conservative, but not so wide that a seam inside the window cannot be shown to
    conform (at most 2–2.5× the measured error)."""
    sigma = Uncertainty()
    gap = max(_figure(c, "gap_rms_mm") for c in ("closing gap", "high-low"))
    step = _figure("high-low", "step_rms_mm")
    assert gap <= sigma.gap_mm <= 2.0 * gap
    assert step <= sigma.step_mm <= 2.5 * step
