"""Frame sources for the teaching engine: one interface for a recording replayed, a real
camera (:mod:`core.camera.source`) or the simulated sensor and stage
(:mod:`core.sim.source`, closed loop).

A source delivers frames in capture order with the light that was on and the stage
position at the exposure; a source that moves a stage takes velocity commands. A frame
whose image could not be decoded arrives with ``image=None`` and an ``error`` (the
session counts it and goes on); ``read()`` returns None at the end of the source, and
raises :class:`SourceFailed` when it cannot go on (a camera unplugged or silent): the
session then ends in ``error`` with that reason and keeps the path taught so far.
"""

from __future__ import annotations

from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from core.bounds import Bounds
from core.errors import FormatError
from core.formats.calibfile import Calibration
from core.formats.recording import Recording


@dataclass(frozen=True)
class Frame:
    """One frame: ``index`` (capture order), ``t`` exposure instant (s), ``light`` "led"
    or "laser", ``stage`` [sx, sy] (mm, world frame) at ``t``, ``image`` H×W uint8/uint16
    (None with ``error`` when it could not be read); ``lost``: frames the source knows
    were lost just before this one (a jump of a camera's frame counter). Ground truth,
    where a simulator has it, stays with the simulator
    (:class:`core.sim.source.SimulatedSource`)."""

    index: int
    t: float
    light: str
    stage: NDArray[np.float64]
    image: np.ndarray | None
    error: str = ""
    lost: int = 0


class SourceFailed(RuntimeError):
    """The source cannot go on; the message is the session's reason, for an operator
    (what happened and what to check)."""


class Stage(Protocol):
    """A velocity-commanded translation stage (mm, mm/s, world frame axes). To add a
    driver for a real stage, implement these on top of its controller's API (e.g. a
    serial or fieldbus jog-velocity command and the encoder readout) and hand it to a
    camera source; the session only calls these (the simulator has its own)."""

    def command_velocity(self, vx: float, vy: float) -> None: ...

    def read_position(self) -> NDArray[np.float64]:
        """The encoder readout [sx, sy] (mm)."""
        ...

    def at_travel_limit(self) -> bool: ...

    def stop(self) -> None:
        """Command zero velocity on every axis."""
        ...


class LatchingStage(Stage, Protocol):
    """A stage whose controller latches its encoders on the camera's exposure signal: the
    position of a frame is looked up by the camera's frame counter, not read after the
    frame arrived (no transfer latency in the position)."""

    def latched_position(self, frame_counter: int) -> NDArray[np.float64] | None:
        """[sx, sy] (mm) latched at exposure number ``frame_counter``; None if unknown."""
        ...


#: the stage's travel speed while teaching (mm/min; the paper's 2300) and its range:
#: declared once (the sources, REST, the console and the command line take these)
TRAVEL_SPEED_MM_MIN = 2300.0
TRAVEL_SPEED_BOUNDS = Bounds(100.0, 20000.0)
#: the camera's frame rate (1/s; the paper's 30 fps) and its allowed range
FRAME_RATE_FPS = 30.0
FRAME_RATE_BOUNDS = Bounds(1.0, 200.0)


class FrameSource(Protocol):
    """What a teaching session reads frames from."""

    calibration: Calibration
    fps: float
    #: the stage's travel speed along y (mm/s, world frame; 0: no stage moves)
    vy: float
    #: the source moves a stage that follows :meth:`command_velocity`
    closed_loop: bool
    #: a description for status displays
    name: str

    def read(self) -> Frame | None: ...

    def command_velocity(self, vx_mm_s: float, vy_mm_s: float | None = None) -> None:
        """Velocity (mm/s, world axes); ``vy_mm_s`` None keeps the travel speed."""
        ...

    def at_limit(self) -> bool: ...

    def close(self) -> None: ...


class RecordingSource:
    """Replay of a recording folder, as fast as the reader asks (no stage). The next
    ``prefetch`` frames are read and decoded ahead in a pool of ``workers`` threads (PNG
    decoding leaves Python's lock: the session's vision runs meanwhile); 0: each frame
    read when asked."""

    closed_loop = False
    vy = 0.0

    def __init__(self, path: str | Path, *, prefetch: int = 6, workers: int = 2) -> None:
        self.recording = Recording.open(path)
        self.calibration = self.recording.calibration
        self.fps = self.recording.fps
        self.name = f"recording {self.recording.path.name}"
        self._next = 0
        self._prefetch = max(0, int(prefetch))
        self._pool = (ThreadPoolExecutor(max(1, workers), thread_name_prefix="replay-decode")
                      if self._prefetch else None)
        self._ahead: deque[Future[tuple[np.ndarray | None, str]]] = deque()
        self._queued = 0  # frames handed to the pool so far

    def __len__(self) -> int:
        return len(self.recording)

    def _load(self, i: int) -> tuple[np.ndarray | None, str]:
        try:
            return self.recording.image(i), ""
        except FormatError as exc:
            return None, str(exc)

    def read(self) -> Frame | None:
        if self._next >= len(self.recording):
            return None
        i = self._next
        self._next += 1
        info = self.recording.frames[i]
        if self._pool is None:
            image, error = self._load(i)
        else:
            while self._queued < min(len(self.recording), i + 1 + self._prefetch):
                self._ahead.append(self._pool.submit(self._load, self._queued))
                self._queued += 1
            image, error = self._ahead.popleft().result()
        return Frame(info.index, info.t, info.light, info.stage[:2].copy(), image, error)

    def command_velocity(self, vx_mm_s: float, vy_mm_s: float | None = None) -> None:
        """A replay cannot move the stage: ignored."""

    def at_limit(self) -> bool:
        return False

    def close(self) -> None:
        self._next = len(self.recording)
        if self._pool is not None:
            for f in self._ahead:
                f.cancel()
            self._ahead.clear()
            self._pool.shutdown(wait=False, cancel_futures=True)
