"""A simulated two-axis translation stage: velocity commands, acceleration limits,
travel limits and an encoder readout.

Positions are the stage position ``s = [sx, sy]`` of ``docs/formats.md`` (mm,
world frame; the workpiece moves with the stage, ``P_W = P_work + s``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray


@dataclass
class AxisState:
    position: float = 0.0  # mm
    velocity: float = 0.0  # mm/s
    command: float = 0.0  # commanded velocity, mm/s


@dataclass
class SimStage:
    """Two velocity-controlled axes (x, y).

    Each axis ramps its velocity toward the command at most ``accel_limit`` mm/s², never
    exceeds ``speed_limit`` mm/s, and stops at its travel limits (``at_limit`` reports
    it). Integration over a step is exact for this piecewise-constant-acceleration model.
    """

    position: ArrayLike = (0.0, 0.0)
    speed_limit: tuple[float, float] = (100.0, 100.0)  # mm/s
    accel_limit: tuple[float, float] = (2000.0, 2000.0)  # mm/s²
    travel: tuple[tuple[float, float], tuple[float, float]] = ((-150.0, 150.0), (-250.0, 250.0))
    encoder_resolution: float = 0.0005  # mm per count
    time: float = 0.0
    axes: list[AxisState] = field(init=False)
    at_limit: list[bool] = field(init=False)

    def __post_init__(self) -> None:
        p = np.asarray(self.position, dtype=np.float64).reshape(2)
        self.axes = [AxisState(float(p[0])), AxisState(float(p[1]))]
        self.at_limit = [False, False]
        for i, (lo, hi) in enumerate(self.travel):
            if not lo <= p[i] <= hi:
                raise ValueError(f"start position {p[i]} of axis {'xy'[i]} outside travel "
                                 f"[{lo}, {hi}]")

    def command_velocity(self, vx: float, vy: float) -> None:
        """Set the commanded velocity of both axes (mm/s), clipped to the speed limits."""
        for axis, v, vmax in zip(self.axes, (vx, vy), self.speed_limit, strict=True):
            if not np.isfinite(v):
                raise ValueError("velocity command must be finite")
            axis.command = float(np.clip(v, -vmax, vmax))

    def advance(self, dt: float) -> None:
        """Let ``dt`` seconds pass."""
        if dt < 0:
            raise ValueError("time runs forward only")
        for i, axis in enumerate(self.axes):
            a = self.accel_limit[i]
            dv = axis.command - axis.velocity
            t_ramp = min(abs(dv) / a, dt) if a > 0 else 0.0
            acc = np.sign(dv) * a
            pos = axis.position + axis.velocity * t_ramp + 0.5 * acc * t_ramp**2
            vel = axis.velocity + acc * t_ramp
            pos += vel * (dt - t_ramp)
            lo, hi = self.travel[i]
            self.at_limit[i] = not lo <= pos <= hi
            if self.at_limit[i]:
                pos = float(np.clip(pos, lo, hi))
                vel = 0.0
            axis.position, axis.velocity = float(pos), float(vel)
        self.time += dt

    @property
    def true_position(self) -> NDArray[np.float64]:
        """Exact stage position [sx, sy] (mm)."""
        return np.array([a.position for a in self.axes])

    @property
    def velocity(self) -> NDArray[np.float64]:
        """Current velocity [vx, vy] (mm/s)."""
        return np.array([a.velocity for a in self.axes])

    def read_encoders(self) -> NDArray[np.float64]:
        """Encoder readout [sx, sy] (mm), quantised to ``encoder_resolution``."""
        r = self.encoder_resolution
        return np.round(self.true_position / r) * r if r > 0 else self.true_position

    # -- the Stage protocol of core.teach.sources---------------------------------------
    def read_position(self) -> NDArray[np.float64]:
        """Encoder readout [sx, sy] (mm)."""
        return self.read_encoders()

    def at_travel_limit(self) -> bool:
        return any(self.at_limit)

    def stop(self) -> None:
        self.command_velocity(0.0, 0.0)
