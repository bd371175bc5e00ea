"""The simulated PLC's axis model against the motion it promises, worked out by hand:
the setpoint waits out the servo delay, the velocity ramps within the acceleration and
jerk limits in the jerk-limited time, the following error at a constant velocity is
v · lag, the soft limits and the following-error limit fault and stop the axis, the
encoder counts in its resolution with its noise."""

from __future__ import annotations

import numpy as np
import pytest

from core.sim.axis import STEP_S, Axis, AxisParams


def _trace(axis: Axis, until: float, dt: float = STEP_S):
    t, v, a, x = [], [], [], []
    while axis.time < until - 1e-12:
        axis.advance(min(until, axis.time + dt))
        t.append(axis.time)
        v.append(axis.velocity)
        a.append(axis.acceleration)
        x.append(axis.position)
    return np.array(t), np.array(v), np.array(a), np.array(x)


def test_a_velocity_step_waits_the_servo_delay_and_ramps_within_the_limits():
    p = AxisParams(max_acceleration_mm_s2=2000.0, max_jerk_mm_s3=1e5, servo_delay_s=0.004)
    axis = Axis(p)
    axis.set_velocity(50.0, at=0.0)
    t, v, a, x = _trace(axis, 0.2)
    assert np.all(x[t <= 0.004 + 1e-9] == 0.0)  # nothing before the delay
    assert np.abs(a).max() <= 2000.0 + 1e-6
    ramping = v[1:] < 50.0 - 1e-9  # (the step that lands on the target ends the ramp)
    assert np.abs(np.diff(a) / STEP_S)[ramping].max() <= 1e5 * (1 + 1e-6)
    assert v.max() <= 50.0 + 1e-9  # no overshoot
    # jerk-limited: v/a + a/j = 0.025 + 0.02 s after the delay (50 > a²/j = 40 mm/s)
    reached = t[np.argmax(v >= 50.0 - 1e-9)]
    assert reached == pytest.approx(0.004 + 0.045, abs=3 * STEP_S)


def test_the_following_error_at_constant_velocity_is_velocity_times_lag():
    axis = Axis(AxisParams(lag_s=0.002, servo_delay_s=0.0))
    axis.set_velocity(40.0, at=0.0)
    axis.advance(0.5)
    assert axis.following_error == pytest.approx(40.0 * 0.002, rel=1e-6)
    assert axis.velocity == 40.0


def test_a_position_setpoint_is_reached_without_fault():
    axis = Axis(AxisParams(servo_delay_s=0.0))
    axis.set_position(3.0, at=0.0)
    axis.advance(2.0)
    assert axis.position == pytest.approx(3.0, abs=1e-4) and not axis.fault


def test_leaving_a_soft_limit_faults_and_stops_the_axis():
    p = AxisParams(soft_max_mm=5.0, max_acceleration_mm_s2=1000.0, servo_delay_s=0.0)
    axis = Axis(p)
    axis.set_velocity(20.0, at=0.0)
    axis.advance(1.0)
    assert axis.fault.startswith("soft limit")
    assert axis.velocity == 0.0
    # the profile, v · lag ahead of the load when the load crossed (within a step), stops
    # at the maximum deceleration v²/(2a) = 0.2 mm beyond; the load catches up with it
    assert 5.0 < axis.position <= 5.0 + 0.2 + 20.0 * (p.lag_s + STEP_S) + 1e-6
    axis.set_velocity(-5.0, at=axis.time)  # ignored until reset
    axis.advance(axis.time + 0.1)
    assert axis.velocity == 0.0
    axis.reset()
    axis.set_velocity(-5.0, at=axis.time)
    axis.advance(axis.time + 0.5)
    assert axis.velocity == -5.0 and not axis.fault


def test_a_following_error_over_its_limit_faults():
    axis = Axis(AxisParams(lag_s=0.05, following_error_limit_mm=1.0, servo_delay_s=0.0))
    axis.set_velocity(100.0, at=0.0)  # 100 mm/s × 50 ms = 5 mm behind
    axis.advance(1.0)
    assert axis.fault.startswith("following error")


def test_the_encoder_counts_in_its_resolution_with_its_noise():
    axis = Axis(AxisParams(encoder_resolution_mm=0.001, encoder_noise_mm=0.0))
    assert axis.reading(position=1.23449) == pytest.approx(1.234)
    noisy = Axis(AxisParams(encoder_resolution_mm=0.0, encoder_noise_mm=0.002))
    rng = np.random.default_rng(0)
    r = np.array([noisy.reading(rng) for _ in range(4000)])
    assert r.std() == pytest.approx(0.002, rel=0.05) and abs(r.mean()) < 2e-4


def test_bad_parameters_and_setpoints_are_refused_naming_them():
    with pytest.raises(ValueError, match="max_velocity_mm_s"):
        AxisParams(max_velocity_mm_s=0.0)
    with pytest.raises(ValueError, match="soft_min_mm"):
        AxisParams(soft_min_mm=5.0, soft_max_mm=1.0)
    with pytest.raises(ValueError, match="velocity setpoint"):
        Axis().set_velocity(float("nan"), at=0.0)
