"""The axis model of the simulated PLC (``core.sim.plc``): a servo axis as a PLC's motion
controller drives it, and the two of a stage with the encoder latched at each camera
trigger.

An axis follows a velocity setpoint (or a position setpoint, through a proportional
position loop) that takes effect after the servo delay; its profile generator ramps the
velocity with bounded acceleration and jerk, never above the maximum velocity; the load
follows the profile through the drive's position loop (a first-order lag: at a constant
velocity ``v`` the following error is ``v · lag_s``); the encoder reads the load quantised
to its resolution with Gaussian noise. Leaving the soft limits or a following error over
its limit faults the axis: it stops at the maximum deceleration and holds the fault until
reset (then it may move back inside). Times in s, positions in mm (the stage's
``s = [sx, sy]`` of docs/formats.md)."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from core.bounds import bounded, check_bounds

#: the internal integration step (s); setpoints and triggers fall on exact times
STEP_S = 0.0005
#: the position loop's gain of a position setpoint (1/s): velocity = gain · error
POSITION_GAIN = 20.0


@dataclass(frozen=True, kw_only=True)
class AxisParams:
    """One servo axis. Each field: default, unit, range and what it does, in its
    declaration."""

    max_velocity_mm_s: float = bounded(100.0, 0.0, 10000.0, lo_open=True, unit="mm/s",
                                       doc="the profile's velocity limit")
    max_acceleration_mm_s2: float = bounded(2000.0, 0.0, 1e6, lo_open=True, unit="mm/s²",
                                            doc="the profile's acceleration limit")
    max_jerk_mm_s3: float = bounded(1e5, 0.0, 1e9, lo_open=True, unit="mm/s³",
                                    doc="the profile's jerk limit")
    servo_delay_s: float = bounded(0.004, 0.0, 1.0, unit="s", doc="a setpoint takes effect "
                                   "this long after it is written (bus cycle, interpolator)")
    lag_s: float = bounded(0.002, 0.0, 1.0, unit="s", doc="the drive's position loop as a "
                           "first-order lag: at velocity v the following error is v · lag")
    following_error_limit_mm: float = bounded(0.5, 0.0, 1000.0, lo_open=True, unit="mm",
                                              doc="a larger following error faults the axis")
    encoder_resolution_mm: float = bounded(0.0005, 0.0, 1.0, unit="mm", doc="one encoder "
                                           "count (0: not quantised)")
    encoder_noise_mm: float = bounded(0.0, 0.0, 1.0, unit="mm", doc="the reading's "
                                      "Gaussian noise σ")
    soft_min_mm: float = bounded(-250.0, -1e6, 1e6, unit="mm", doc="the soft limit, low")
    soft_max_mm: float = bounded(250.0, -1e6, 1e6, unit="mm", doc="the soft limit, high")

    def __post_init__(self) -> None:
        check_bounds(self)
        if self.soft_min_mm >= self.soft_max_mm:
            raise ValueError("soft_min_mm: must be below soft_max_mm")


@dataclass
class Axis:
    """One axis in time (see the module): :meth:`set_velocity` / :meth:`set_position`
    at a time, :meth:`advance` to a later time, :meth:`reading` the encoder."""

    params: AxisParams = field(default_factory=AxisParams)
    position: float = 0.0
    time: float = 0.0
    #: the profile's (commanded) position, velocity and acceleration
    profile_mm: float = field(init=False)
    velocity: float = field(init=False, default=0.0)
    acceleration: float = field(init=False, default=0.0)
    #: why the axis stopped (soft limit, following error, an external fault); "" none
    fault: str = field(init=False, default="")
    _pending: deque[tuple[float, str, float]] = field(init=False, default_factory=deque)
    _mode: str = field(init=False, default="velocity")
    _target: float = field(init=False, default=0.0)

    def __post_init__(self) -> None:
        self.profile_mm = self.position
        if not self.params.soft_min_mm <= self.position <= self.params.soft_max_mm:
            raise ValueError(f"position {self.position} outside the soft limits")

    # -- setpoints -----------------------------------------------------------------
    def set_velocity(self, v_mm_s: float, at: float) -> None:
        """The velocity setpoint (mm/s, clipped to the maximum) written at time ``at``;
        it takes effect ``servo_delay_s`` later."""
        if not math.isfinite(v_mm_s):
            raise ValueError("velocity setpoint: must be finite")
        vmax = self.params.max_velocity_mm_s
        self._pending.append((at + self.params.servo_delay_s, "velocity",
                              float(np.clip(v_mm_s, -vmax, vmax))))

    def set_position(self, x_mm: float, at: float) -> None:
        """A position setpoint (mm) written at ``at`` (reached through the position
        loop, :data:`POSITION_GAIN`)."""
        if not math.isfinite(x_mm):
            raise ValueError("position setpoint: must be finite")
        self._pending.append((at + self.params.servo_delay_s, "position", float(x_mm)))

    def trip(self, reason: str) -> None:
        """Fault the axis now (an external fault, the E-stop, the watchdog): it stops at
        the maximum deceleration; setpoints are ignored until :meth:`reset`."""
        if not self.fault:
            self.fault = reason
        self._pending.clear()
        self._mode, self._target = "velocity", 0.0

    def reset(self) -> None:
        """Clear the fault (the axis stays where it is, at rest)."""
        self.fault = ""
        self.profile_mm = self.position
        self._pending.clear()
        self._mode, self._target = "velocity", 0.0

    # -- time ----------------------------------------------------------------------
    def advance(self, until: float) -> None:
        """Integrate to time ``until`` (s) in steps of at most :data:`STEP_S`, each
        setpoint applied at its own time."""
        if until < self.time:
            raise ValueError("time runs forward only")
        while self.time < until - 1e-12:
            t_next = min(until, self.time + STEP_S)
            if self._pending and self._pending[0][0] < t_next:
                t_next = max(self.time, self._pending[0][0])
            self._step(t_next - self.time)
            self.time = t_next
            while self._pending and self._pending[0][0] <= self.time + 1e-12:
                _, mode, value = self._pending.popleft()
                if not self.fault:
                    self._mode, self._target = mode, value

    def _step(self, dt: float) -> None:
        if dt <= 0:
            return
        p = self.params
        if self._mode == "position":
            target_v = float(np.clip(POSITION_GAIN * (self._target - self.profile_mm),
                                     -p.max_velocity_mm_s, p.max_velocity_mm_s))
        else:
            target_v = self._target
        a_max = p.max_acceleration_mm_s2
        jerk = p.max_jerk_mm_s3
        a_start = self.acceleration
        if self.fault:  # a fault stops at the maximum deceleration, jerk unlimited
            a_new = -math.copysign(a_max, self.velocity) if abs(self.velocity) > 1e-12 else 0.0
            a_start = a_new
            v_new = self.velocity + a_new * dt
            if self.velocity * v_new <= 0:
                v_new, a_new = 0.0, 0.0
        else:
            # jerk-limited tracking of the target velocity, along the sign of what
            # remains: the largest acceleration at the step's end from which a ramp to
            # zero at the jerk limit (a²/2j) still fits in what remains after the step,
            # at most the maximum, reached at the jerk limit
            rem = target_v - self.velocity
            sign = 1.0 if rem >= 0 else -1.0
            a_along = a_start * sign
            after = abs(rem) - 0.5 * a_along * dt
            half = 0.5 * jerk * dt
            wanted = min(a_max, -half + math.sqrt(half * half + 2.0 * jerk * after)) \
                if after > 0 else 0.0
            a_along_new = float(np.clip(wanted, a_along - jerk * dt, a_along + jerk * dt))
            v_new = self.velocity + sign * 0.5 * (a_along + a_along_new) * dt
            a_new = sign * a_along_new
            if (target_v - v_new) * sign < 0 or (a_along_new == 0 and
                                                 abs(target_v - v_new) < jerk * dt * dt):
                v_new, a_new = target_v, 0.0  # (landed on the target)
        self.acceleration = a_new
        v_new = float(np.clip(v_new, -p.max_velocity_mm_s, p.max_velocity_mm_s))
        start = self.profile_mm
        self.profile_mm += 0.5 * (self.velocity + v_new) * dt
        self.velocity = v_new
        # the load through the drive's lag, x' = (profile − x) / lag: exact over a step
        # in which the profile moves at a constant rate
        if p.lag_s > 0:
            rate = (self.profile_mm - start) / dt
            k = math.exp(-dt / p.lag_s)
            self.position = self.profile_mm - rate * p.lag_s + \
                (self.position - start + rate * p.lag_s) * k
        else:
            self.position = self.profile_mm
        if self.fault:
            return
        outward = (self.position > p.soft_max_mm and self.velocity > 0) or \
            (self.position < p.soft_min_mm and self.velocity < 0)
        if outward:  # (back inside from beyond a limit is allowed)
            self.trip(f"soft limit: {self.position:.3f} mm outside [{p.soft_min_mm:g}, "
                      f"{p.soft_max_mm:g}] mm")
        elif abs(self.following_error) > p.following_error_limit_mm:
            self.trip(f"following error: {self.following_error:.3f} mm over the "
                      f"{p.following_error_limit_mm:g} mm limit")

    @property
    def following_error(self) -> float:
        """The profile's position less the load's (mm)."""
        return self.profile_mm - self.position

    def reading(self, rng: np.random.Generator | None = None, position: float | None = None
                ) -> float:
        """The encoder's reading of the load (or of ``position``), mm: quantised to its
        resolution, with its noise (``rng``)."""
        x = self.position if position is None else position
        p = self.params
        if p.encoder_noise_mm > 0 and rng is not None:
            x += float(rng.normal(0.0, p.encoder_noise_mm))
        if p.encoder_resolution_mm > 0:
            x = round(x / p.encoder_resolution_mm) * p.encoder_resolution_mm
        return x
