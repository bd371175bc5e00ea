"""Frame sources for the teaching engine: one interface for the simulated sensor and
stage (closed loop), a recording replayed, or a real camera.

A source delivers frames in capture order with the light that was on and the stage
position at the exposure; a source that moves a stage takes velocity commands. A frame
whose image could not be decoded arrives with ``image=None`` and an ``error`` (the
session counts it and goes on); ``read()`` returns None at the end of the source.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from core.calibfile import Calibration
from core.errors import FormatError
from core.recording import Recording


@dataclass(frozen=True)
class Frame:
    """One frame: ``index`` (capture order), ``t`` exposure instant (s), ``light`` "led"
    or "laser", ``stage`` [sx, sy] (mm, world frame) at ``t``, ``image`` H×W uint8/uint16
    (None with ``error`` when it could not be read), ``truth`` the simulator's ground
    truth if any."""

    index: int
    t: float
    light: str
    stage: NDArray[np.float64]
    image: np.ndarray | None
    error: str = ""
    truth: Any = None


class Stage(Protocol):
    """A velocity-commanded translation stage (mm, mm/s, world frame axes). To add a
    driver for a real stage, implement these on top of its controller's API (e.g. a
    serial or fieldbus jog-velocity command and the encoder readout) and hand it to a
    camera source; the session only calls these. :class:`core.sim.stage.SimStage` is the
    simulated implementation."""

    def command_velocity(self, vx: float, vy: float) -> None: ...

    def read_position(self) -> NDArray[np.float64]:
        """The encoder readout [sx, sy] (mm)."""
        ...

    def at_travel_limit(self) -> bool: ...

    def stop(self) -> None:
        """Command zero velocity on every axis."""
        ...


class FrameSource(Protocol):
    """What a teaching session reads frames from."""

    calibration: Calibration
    fps: float
    #: the source moves a stage that follows :meth:`command_velocity`
    closed_loop: bool
    #: a description for status displays
    name: str

    def read(self) -> Frame | None: ...

    def command_velocity(self, vx_mm_s: float, vy_mm_s: float) -> None: ...

    def at_limit(self) -> bool: ...

    def close(self) -> None: ...


class RecordingSource:
    """Replay of a recording folder, as fast as the reader asks (no stage)."""

    closed_loop = False

    def __init__(self, path: str | Path) -> None:
        self.recording = Recording.open(path)
        self.calibration = self.recording.calibration
        self.fps = self.recording.fps
        self.name = f"recording {self.recording.path.name}"
        self._next = 0

    def __len__(self) -> int:
        return len(self.recording)

    def read(self) -> Frame | None:
        if self._next >= len(self.recording):
            return None
        i = self._next
        self._next += 1
        info = self.recording.frames[i]
        try:
            image, error = self.recording.image(i), ""
        except FormatError as exc:
            image, error = None, str(exc)
        return Frame(info.index, info.t, info.light, info.stage[:2].copy(), image, error)

    def command_velocity(self, vx_mm_s: float, vy_mm_s: float) -> None:
        """A replay cannot move the stage: ignored."""

    def at_limit(self) -> bool:
        return False

    def close(self) -> None:
        self._next = len(self.recording)


class SimulatedSource:
    """The digital twin in closed loop: the commanded velocities move the simulated
    stage; the run starts ``lead_in_mm`` before the workpiece's teaching range with the
    seam centred under the camera and ends ``overrun_mm`` after it (or at a travel
    limit), so that the taught path covers the whole range.

    ``realtime``: frames are delivered at the frame rate when the machine keeps up;
    otherwise (or with ``realtime=False``) simulated time advances one frame period per
    frame and no frame is ever skipped.
    """

    closed_loop = True

    def __init__(self, workpiece: Any, fps: float = 30.0, speed_mm_min: float = 2300.0,
                 seed: int = 0, realtime: bool = False, rig: Any = None,
                 start_offset_mm: float = 0.0, lead_in_mm: float = 6.0,
                 overrun_mm: float = 6.0, config: Any = None) -> None:
        from core.sim.openloop import start_stage
        from core.sim.rig import default_rig
        from core.sim.sensor import SimSensor
        from core.sim.stage import SimStage

        if fps <= 0 or speed_mm_min <= 0:
            raise ValueError("fps and speed must be positive")
        self.rig = rig or default_rig()
        self.workpiece = workpiece
        self.calibration = self.rig.calibration()
        self.fps = float(fps)
        self.speed = float(speed_mm_min)
        self.realtime = realtime
        self.name = f"simulated {workpiece.name}"
        self.stage = SimStage()
        self.sensor = SimSensor(workpiece, self.stage, rig=self.rig, fps=fps, seed=seed,
                                config=config)
        # fused points need laser frames on both sides: start a little before the range
        start = start_stage(self.sensor.renderer, workpiece.y_range[0] - lead_in_mm)
        start[0] += start_offset_mm  # an initial tracking error, if asked for
        self.stage.axes[0].position, self.stage.axes[1].position = map(float, start)
        self.vy = -self.speed / 60.0  # the camera moves along +y over the workpiece
        self.stage.axes[1].velocity = self.vy
        self.stage.command_velocity(0.0, self.vy)
        self._end_sy = float(start[1]) - (workpiece.y_range[1] - workpiece.y_range[0]
                                          + lead_in_mm + overrun_mm)
        self._t0 = time.monotonic()
        self._closed = False

    def read(self) -> Frame | None:
        if self._closed or self.stage.true_position[1] < self._end_sy:
            return None
        if self.realtime:
            delay = self._t0 + self.stage.time - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        f = self.sensor.grab()
        return Frame(f.index, f.t, f.light, f.stage.copy(), f.image, "", f)

    def command_velocity(self, vx_mm_s: float, vy_mm_s: float | None = None) -> None:
        """x from the tracker; y stays at the teaching speed unless given."""
        self.stage.command_velocity(vx_mm_s, self.vy if vy_mm_s is None else vy_mm_s)

    def at_limit(self) -> bool:
        return any(self.stage.at_limit)

    def close(self) -> None:
        self._closed = True
