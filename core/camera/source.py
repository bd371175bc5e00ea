"""A real camera as a frame source: what every camera SDK shares (:mod:`core.camera.basler`
for Basler pylon, :mod:`core.camera.harvesters` for GenICam producers), with an optional
stage driver.

**Which light was on** is read from each frame, never from its parity (a dropped frame
would swap the lights): the grabber decodes the frame's own chunk data — the active
sequencer set, or the status of the line that tells the LED is on — *before* it releases
the frame's buffer (:class:`LightScheme`), and hands it over in :class:`Grabbed`.

**Frames lost** show as jumps of the camera's frame counter (``BlockID``): the source numbers
frames by that counter, so a jump is counted (``Frame.lost``) and the frame after it keeps
its own light and stage position. A frame the transport delivered incomplete arrives with no
image and its reason (counted, skipped).

**The stage position** of a frame is, in order of preference: the position latched with the
exposure (given by the grabber, or by a :class:`core.teach.sources.LatchingStage` looked up by
the frame counter), else the encoder readout taken right after the frame arrived (a latency
of one transfer).

**Time** ``t`` is the camera's timestamp of the exposure (s from the first frame); a camera
that stamps nothing (pylon's emulation gives 0) gets the frame counter over the frame rate.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from core.formats.calibfile import Calibration
from core.teach.sources import FRAME_RATE_FPS, TRAVEL_SPEED_MM_MIN, Frame, SourceFailed, Stage

Light = Literal["led", "laser"]


@dataclass(frozen=True)
class LightScheme:
    """How a frame tells which light was on.

    ``"sequencer"``: the camera's sequencer alternates two sets (set ``led_set`` exposes
    for the LED and switches it, the other for the laser) and sends the active set as chunk
    data; ``"line_status"``: the lights are switched outside the camera and the LED's
    *on* signal is wired back into input line ``led_line`` (1-based, ``Line3`` is 3), sent
    as the line-status chunk of each frame."""

    kind: Literal["sequencer", "line_status"] = "sequencer"
    led_set: int = 0
    led_line: int = 3

    def decode(self, *, sequencer_set: int | None, line_status: int | None) -> Light | None:
        """The light of one frame from its chunk values; None when the frame carries no
        chunk for this scheme."""
        if self.kind == "sequencer":
            if sequencer_set is None:
                return None
            return "led" if int(sequencer_set) == self.led_set else "laser"
        if line_status is None:
            return None
        return "led" if int(line_status) >> (self.led_line - 1) & 1 else "laser"


@dataclass(frozen=True)
class Grabbed:
    """One grab result: ``image`` H×W uint8/uint16 (None when the transport delivered the
    frame incomplete, with ``error``), the camera's ``frame_counter`` (unwrapped; None if
    the camera has none), ``timestamp_s`` of the exposure (s, camera clock; None if the
    camera stamps nothing), the ``light`` decoded from the frame's chunks (None: unknown),
    and the stage position [sx, sy] (mm) latched at the exposure, if any."""

    image: np.ndarray | None
    frame_counter: int | None = None
    timestamp_s: float | None = None
    light: Light | None = None
    stage: NDArray[np.float64] | None = None
    error: str = ""


class Grabber(Protocol):
    """An opened, streaming camera."""

    name: str

    def grab(self, timeout_s: float) -> Grabbed | None:
        """The next frame, or None when none arrived within ``timeout_s``; raises
        :class:`core.teach.sources.SourceFailed` when the camera is gone."""
        ...

    def close(self) -> None:
        """Stop streaming and release the camera (idempotent)."""
        ...


class FrameCounter:
    """Unwraps a camera's frame counter: GigE Vision's 16-bit block ID counts 1…65535 and
    wraps to 1 (``period=65535``); USB3 Vision's is 64-bit (no period)."""

    def __init__(self, period: int | None = None) -> None:
        self.period = period
        self._raw: int | None = None
        self.value = -1

    def step(self, raw: int) -> int:
        """The unwrapped counter of the next frame."""
        if self._raw is None:
            self._raw, self.value = raw, raw
            return raw
        delta = raw - self._raw
        if delta <= 0 and self.period:
            delta += self.period
        if delta <= 0:  # a restarted counter (the camera was reset): no loss known
            delta = 1
        self._raw, self.value = raw, self.value + delta
        return self.value


class CameraSource:
    """Frames from a grabber, lights and counters from each frame, positions from the
    stage (see the module). ``timeout_s``: a grab that waits longer ends the session."""

    def __init__(self, grabber: Grabber, calibration: Calibration, stage: Stage | None = None,
                 fps: float = FRAME_RATE_FPS, timeout_s: float = 2.0,
                 speed_mm_min: float = TRAVEL_SPEED_MM_MIN, name: str | None = None,
                 waiting_for: str = "") -> None:
        self.grabber = grabber
        self.calibration = calibration
        self.stage = stage
        self.fps = float(fps)
        self.timeout_s = float(timeout_s)
        self.closed_loop = stage is not None
        self.vy = -speed_mm_min / 60.0 if stage is not None else 0.0
        self.name = name or grabber.name
        #: what a timeout waited for (shown in its reason), e.g. "a trigger on Line1"
        self.waiting_for = waiting_for
        self._next = 0
        self._first_counter: int | None = None
        self._last_counter: int | None = None
        self._t0: float | None = None
        self._closed = False

    def read(self) -> Frame | None:
        if self._closed:
            return None
        g = self.grabber.grab(self.timeout_s)
        if g is None:
            wait = f" (waiting for {self.waiting_for})" if self.waiting_for else ""
            raise SourceFailed(f"no frame from {self.name} within {self.timeout_s:g} s{wait}: "
                               "is the camera streaming and its trigger wired?")
        index, lost = self._number(g.frame_counter)
        if g.timestamp_s is not None:
            if self._t0 is None:
                self._t0 = g.timestamp_s - index / self.fps
            t = g.timestamp_s - self._t0
        else:
            t = index / self.fps
        stage = self._position(g)
        if g.image is None:
            return Frame(index, t, "", stage, None, g.error or "incomplete frame", lost)
        w, h = self.calibration.image_size
        if g.image.shape != (h, w):
            return Frame(index, t, "", stage, None,
                         f"image is {g.image.shape[1]}×{g.image.shape[0]}, the calibration "
                         f"is for {w}×{h}", lost)
        if g.light is None:
            return Frame(index, t, "", stage, None,
                         "the frame carries no light signal: which light was on is unknown "
                         "(enable the camera's chunk data: sequencer set or line status)", lost)
        return Frame(index, t, g.light, stage, g.image, "", lost)

    def _number(self, counter: int | None) -> tuple[int, int]:
        """(index from the first frame, frames lost just before)."""
        if counter is None:
            index, self._next = self._next, self._next + 1
            return index, 0
        if self._first_counter is None:
            self._first_counter = counter
        lost = 0 if self._last_counter is None else max(counter - self._last_counter - 1, 0)
        self._last_counter = counter
        return counter - self._first_counter, lost

    def _position(self, g: Grabbed) -> NDArray[np.float64]:
        if g.stage is not None:
            return np.asarray(g.stage, dtype=np.float64)[:2].copy()
        if self.stage is not None:
            latched = getattr(self.stage, "latched_position", None)
            if latched is not None and g.frame_counter is not None:
                p = latched(g.frame_counter)
                if p is not None:
                    return np.asarray(p, dtype=np.float64)[:2].copy()
            return np.asarray(self.stage.read_position(), dtype=np.float64)[:2].copy()
        return np.zeros(2)

    def command_velocity(self, vx_mm_s: float, vy_mm_s: float | None = None) -> None:
        if self.stage is not None:
            self.stage.command_velocity(vx_mm_s, self.vy if vy_mm_s is None else vy_mm_s)

    def at_limit(self) -> bool:
        return self.stage.at_travel_limit() if self.stage is not None else False

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            if self.stage is not None:
                self.stage.stop()
        finally:
            self.grabber.close()
