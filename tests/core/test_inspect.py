"""The joint specification and the weldability verdict against analytic seams: known gap
and step profiles whose crossings of the limits are computed here, bridged stretches (not
measured, never a pass), ISO 5817's numbers as the standard prints them."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import norm

from core.inspect import (
    FAIL,
    NOT_MEASURED,
    PASS,
    JointSpec,
    Limit,
    SpecError,
    Uncertainty,
    inspect_seam,
    iso5817_misalignment,
    laser_butt_window,
)

# ISO 5817 linear misalignment h (mm) as the standard's table gives it
ISO_TABLE = [(1.0, "D", 0.45), (1.0, "C", 0.35), (1.0, "B", 0.30), (3.0, "B", 0.50),
             (4.0, "D", 1.00), (4.0, "C", 0.60), (4.0, "B", 0.40), (40.0, "D", 5.00),
             (40.0, "C", 4.00), (40.0, "B", 3.00)]


@pytest.mark.parametrize(("t", "level", "h"), ISO_TABLE)
def test_iso_5817_misalignment_limits_are_the_standards(t, level, h):
    spec = iso5817_misalignment(t, level)
    assert spec.limit_mm("step") == pytest.approx(h, abs=1e-12)
    assert spec.limit_mm("gap") is None
    assert "rule of thumb" in spec.source


def test_the_laser_window_takes_the_smaller_gap_limit():
    thin = laser_butt_window(1.0, spot_diameter_mm=0.6, gap_fraction_of_spot=0.3)
    assert thin.limit_mm("gap") == pytest.approx(0.1)  # 0.1 t < 0.18
    thick = laser_butt_window(3.0, spot_diameter_mm=0.6, gap_fraction_of_spot=0.3)
    assert thick.limit_mm("gap") == pytest.approx(0.18)  # 0.3 × spot < 0.3
    assert thick.limit_mm("step") == pytest.approx(0.3)
    assert thick.limit_mm("offset") == pytest.approx(0.3)  # the focal radius


def test_a_gap_leaving_the_window_fails_where_the_truth_says():
    """A gap opening linearly 0.02 → 0.10 mm over 100 mm against 0.05 mm: the fail
    stretch starts where g + z·σ reaches the limit (conformance shown at 5 % risk)."""
    s = np.linspace(0.0, 100.0, 1001)
    gap = 0.02 + 0.08 * s / 100.0
    spec = JointSpec("gap 0.05", thickness_mm=1.0, limits={"gap": Limit(constant_mm=0.05)})
    sigma = Uncertainty(gap_mm=0.004)
    v = inspect_seam(s, spec=spec, gap_mm=gap, sigma=sigma)
    z = norm.ppf(0.95)
    start = (0.05 - z * 0.004 - 0.02) / 0.08 * 100.0  # where P(exceed) passes 5 %
    assert not v.go and len(v.stretches) == 1
    w = v.stretches[0]
    assert w.quantity == "gap" and abs(w.from_mm - start) <= 0.1 and w.to_mm == 100.0
    assert w.worst_mm == pytest.approx(0.10) and w.limit_mm == 0.05
    q = v.quantities[0]
    k = int(np.searchsorted(s, 30.0))  # 0.044 mm measured: 6.7 % to exceed 0.05
    assert q.p_exceed[k] == pytest.approx(1 - norm.cdf((0.05 - gap[k]) / 0.004), abs=1e-9)
    assert v.coverage_pct == 100.0
    assert v.stats["gap"] == pytest.approx((0.02, 0.06, 0.096, 0.10), abs=1e-6)


def test_a_bridged_stretch_is_not_measured_and_never_passes():
    s = np.linspace(0.0, 50.0, 501)
    gap = np.full(len(s), 0.03)
    conf = np.ones(len(s))
    conf[100:150] = 0.0  # bridged: the groove was not seen
    gap[300:320] = np.nan  # no width measured
    spec = laser_butt_window(1.0, spot_diameter_mm=0.6)
    v = inspect_seam(s, spec=spec, gap_mm=gap, step_mm=np.zeros(len(s)), confidence=conf)
    assert (v.state[100:150] == NOT_MEASURED).all() and (v.state[300:320] == NOT_MEASURED).all()
    assert (v.state[:100] == PASS).all() and not (v.state == FAIL).any()
    assert v.coverage_pct == pytest.approx(100 * (1 - 70 / 501), abs=1e-3)
    assert not v.go and "measured" in v.reason  # 86 % < 95 %
    assert v.unjudged == ("offset",) and "not judged (no data): offset" in v.reason
    assert inspect_seam(s, spec=spec, gap_mm=gap, step_mm=np.zeros(len(s)), confidence=conf,
                        min_coverage_pct=80.0).go


def test_a_high_low_step_against_iso_5817_b_at_one_millimetre():
    """A 0.3 mm step over 20–60 mm on a 1 mm sheet: ISO 5817 B allows 0.3 mm, so with the
    measurement's uncertainty conformance is not shown there (P = 50 %): out of window at
    the step's ends within a point; level D (0.45 mm) passes it."""
    s = np.linspace(0.0, 80.0, 801)
    step = np.where((s >= 20.0) & (s <= 60.0), 0.3, 0.0)
    v = inspect_seam(s, spec=iso5817_misalignment(1.0, "B"), step_mm=step)
    # the ends where the value interpolated between the neighbouring points reaches
    # 0.3 − z·σ (P(exceed) = 5 %): 0.0918 of the 0.1 mm spacing into the jump
    f = (0.3 - norm.ppf(0.95) * 0.015) / 0.3
    ((lo, hi),) = [(w.from_mm, w.to_mm) for w in v.stretches]
    assert lo == pytest.approx(19.9 + 0.1 * f, abs=1e-3)
    assert hi == pytest.approx(60.1 - 0.1 * f, abs=1e-3)
    assert v.quantities[0].p_exceed[400] == pytest.approx(0.5)
    d = inspect_seam(s, spec=iso5817_misalignment(1.0, "D"), step_mm=step)
    assert d.go and not d.stretches and math.isclose(d.coverage_pct, 100.0)


def test_bad_specifications_name_the_field():
    with pytest.raises(SpecError, match="thickness_mm"):
        JointSpec("x", thickness_mm=0.0, limits={"gap": Limit(constant_mm=0.1)})
    with pytest.raises(SpecError, match="limits: unknown"):
        JointSpec("x", thickness_mm=1.0, limits={"width": Limit(constant_mm=0.1)})
    with pytest.raises(SpecError, match="cap_mm"):
        Limit(coefficient=0.1, cap_mm=-1.0)
    with pytest.raises(SpecError, match="coefficient"):
        Limit(coefficient=float("nan"))
    with pytest.raises(SpecError, match="0.5 mm"):
        iso5817_misalignment(0.3)
    # a thickness or a cap that leaves a limit of ~0 mm in effect is a typing error
    with pytest.raises(SpecError, match="thickness_mm"):
        JointSpec("x", thickness_mm=1e-300, limits={"gap": Limit(coefficient=0.1)})
    with pytest.raises(SpecError, match="limits.gap"):
        JointSpec("x", thickness_mm=1.0, limits={"gap": Limit(coefficient=0.1,
                                                              cap_mm=1e-300)})
    with pytest.raises(SpecError, match="limits.step"):
        JointSpec("x", thickness_mm=0.05, limits={"step": Limit(coefficient=0.01)})
    with pytest.raises(SpecError, match="level"):
        iso5817_misalignment(1.0, "A")  # type: ignore[arg-type]
    with pytest.raises(SpecError, match="none of the quantities"):
        inspect_seam(np.arange(3.0), spec=iso5817_misalignment(1.0), gap_mm=np.zeros(3))
    with pytest.raises(SpecError, match="values for"):
        inspect_seam(np.arange(3.0), spec=iso5817_misalignment(1.0), step_mm=np.zeros(2))


def _straight_path(s, width, step, confidence=None):
    from core.formats.pathfile import ProcessedPath
    m = len(s)
    p = np.c_[s, np.zeros(m), np.zeros(m)]
    return ProcessedPath(p, np.tile([1.0, 0, 0], (m, 1)), np.tile([0, 0, 1.0], (m, 1)),
                         np.asarray(width, float), np.zeros(m), np.arange(m),
                         np.ones(m, bool),
                         np.ones(m) if confidence is None else np.asarray(confidence),
                         np.asarray(step, float))


def test_a_path_is_judged_along_its_length_and_against_a_reference():
    """A straight 100 mm path 0.4 mm beside its reference from 40 mm on (0 before): the
    offset fails there against a 0.3 mm focal radius, gap and step pass; the arc length
    is the path's own."""
    from core.inspect import inspect_path
    s = np.linspace(0.0, 100.0, 201)
    path = _straight_path(s, np.full(201, 0.02), np.full(201, 0.01))
    ref = np.c_[s, np.where(s >= 40.0, -0.4, 0.0), np.zeros(201)]
    # the reference polyline: a jog at 40 mm, so the points on 40..40.5 see the jog
    spec = laser_butt_window(1.0, spot_diameter_mm=0.6)
    res = inspect_path(path, spec=spec, reference=ref)
    assert res.straightness is not None and res.straightness.max_mm == pytest.approx(0.4)
    (w,) = res.verdict.stretches
    assert w.quantity == "offset" and w.to_mm == 100.0 and 39.5 <= w.from_mm <= 40.5
    assert w.limit_mm == pytest.approx(0.3) and w.worst_mm == pytest.approx(0.4)
    no_ref = inspect_path(path, spec=spec)
    assert no_ref.verdict.go and no_ref.verdict.unjudged == ("offset",)
    unmeasured = inspect_path(_straight_path(s, np.full(201, np.nan), np.full(201, 0.01)),
                              spec=spec, reference=ref)
    assert "gap" in unmeasured.verdict.unjudged


def test_the_individuals_chart_by_hand():
    from core.inspect import individuals_chart
    c = individuals_chart([1.0, 3.0, 2.0, 4.0], usl_mm=6.0)
    mr = 5.0 / 3.0  # |3-1|, |2-3|, |4-2|
    assert c.mean == 2.5 and c.mr_mean == pytest.approx(mr)
    assert c.ucl == pytest.approx(2.5 + 3 / 1.128 * mr) and c.mr_ucl == pytest.approx(3.267 * mr)
    assert c.cpk == pytest.approx((6.0 - 2.5) / (3 * mr / 1.128))
    assert not c.out_of_control.any()
    one = individuals_chart([0.05], usl_mm=0.1)
    assert one.cpk is None and "one part" in one.reason
    flat = individuals_chart([0.05, 0.05, 0.05], usl_mm=0.1)
    assert flat.cpk is None and "no spread" in flat.reason


def test_cpk_estimates_the_process_it_samples():
    """500 parts of a normal process (μ 0.03, σ 0.005 mm) against USL 0.05 mm: the true
    Cpk is (0.05 − 0.03)/(3·0.005) = 1.333; the chart's estimate within 8 %, and a shifted
    part is flagged out of control."""
    from core.inspect import individuals_chart
    rng = np.random.default_rng(7)
    x = rng.normal(0.03, 0.005, 500)
    c = individuals_chart(x, usl_mm=0.05)
    assert c.sigma_within == pytest.approx(0.005, rel=0.08)
    assert c.cpk == pytest.approx(0.02 / 0.015, rel=0.08)
    x[250] = 0.03 + 6 * 0.005
    assert individuals_chart(x, usl_mm=0.05).out_of_control[250]
