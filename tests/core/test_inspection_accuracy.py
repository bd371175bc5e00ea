"""The accuracy that backs the verdict, on the held-out seed of the shared runs (7; the
README's figures are of seeds 20–22): the bench's measurement (``bench/inspection.py``,
against the twin's truth) must stay within 1.5× of each figure the README states — the
figures are written here (:data:`CLAIMS`), and the published results are checked against
them, so a regression that ``make bench`` publishes fails here instead of loosening the
bound — and the verdict's default uncertainty must cover what the bench measured."""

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
from tests.support.claims import FALSE_STEP_MEDIAN_MM, STEP_RMS_MM, rounded_up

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


#: what the README states (mm, as written there), per case: (figure, how the bench's rows
#: make it); the tests' bound is 1.5× each
CLAIMS: dict[str, dict[str, tuple[str, str]]] = {
    "closing gap": {"gap_rms_mm": ("0.0036", "rms"), "gap_worst_mm": ("0.0069", "max"),
                    "false_step_median_mm": (FALSE_STEP_MEDIAN_MM, "median"),
                    "stretch_end_mm": ("0.32", "max")},
    "high-low": {"gap_rms_mm": ("0.0026", "rms"), "gap_worst_mm": ("0.0069", "max"),
                 "step_rms_mm": (STEP_RMS_MM, "rms")},
}


@pytest.mark.parametrize("case", sorted(CLAIMS))
def test_the_held_out_seed_stays_within_the_readmes_figures(case):
    r = _bench().run(case, HELD_OUT_SEED)
    for key, (claim, _) in CLAIMS[case].items():
        assert r[key] <= 1.5 * float(claim), (key, r[key], claim)
    assert r["stretches"] == r["true_stretches"], r  # as many as the truth's
    assert r["verdict"] == r["true_verdict"]


@pytest.mark.parametrize("case", sorted(CLAIMS))
def test_the_published_results_are_what_the_claims_say(case):
    """The bench's published rows (bench/results/inspection.json) make figures no worse
    than the claims (as the README rounds them: half its last digit)."""
    for key, (claim, how) in CLAIMS[case].items():
        figure = _figure(case, key, how)
        assert figure <= rounded_up(claim), (key, figure, claim)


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
