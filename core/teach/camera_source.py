"""A real camera as a frame source (GenICam through ``harvesters``: ``pip install
seamteach[camera]``), with an optional stage driver.

**Trigger scheme (the paper's).** The camera's output line toggles at the end of each
exposure (e.g. ``LineSource = ExposureActive`` into a toggle flip-flop, or a
``UserOutput`` flipped by a sequencer) and switches the LED and the laser, so the lights
alternate frame by frame and each exposure sees one light. The light that was on is read
from each frame — the camera embeds the line status in the frame's chunk data
(``ChunkModeActive``, ``ChunkLineStatusAll``) — never from the frame's parity, so a
dropped frame cannot swap the lights. ``light_mask``: the status bit that is high while
the LED is on.

The stage position of a frame is the stage's encoder readout taken right after the frame
arrives (a latency of one transfer; a stage that latches its encoders on the camera's
trigger gives exact positions — pass them through the grabber's ``stage`` field).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from core.formats.calibfile import Calibration
from core.teach.sources import Frame, Stage


@dataclass(frozen=True)
class Grabbed:
    """One image from a grabber: H×W uint8/uint16, its timestamp (s, camera clock), the
    line status word (None if the camera sent none) and optionally the stage position
    latched at the exposure."""

    image: np.ndarray
    timestamp_s: float
    line_status: int | None
    stage: NDArray[np.float64] | None = None


class Grabber(Protocol):
    def grab(self, timeout_s: float) -> Grabbed | None:
        """The next image, or None when none arrived within ``timeout_s``."""
        ...

    def close(self) -> None: ...


class CameraSource:
    """Frames from a grabber, lights from each frame's line status, positions from the
    stage (see the module)."""

    def __init__(self, grabber: Grabber, calibration: Calibration, stage: Stage | None = None,
                 fps: float = 30.0, light_mask: int = 0x1, timeout_s: float = 1.0,
                 speed_mm_min: float = 2300.0, name: str = "camera") -> None:
        self.grabber = grabber
        self.calibration = calibration
        self.stage = stage
        self.fps = float(fps)
        self.light_mask = int(light_mask)
        self.timeout_s = float(timeout_s)
        self.closed_loop = stage is not None
        self.vy = -speed_mm_min / 60.0 if stage is not None else 0.0
        self.name = name
        self._index = 0
        self._t0: float | None = None
        self._closed = False

    def read(self) -> Frame | None:
        if self._closed:
            return None
        g = self.grabber.grab(self.timeout_s)
        index = self._index
        self._index += 1
        if g is None:
            return Frame(index, time.monotonic() - (self._t0 or time.monotonic()), "",
                         np.zeros(2), None, f"no image within {self.timeout_s:g} s")
        if self._t0 is None:
            self._t0 = g.timestamp_s
        t = g.timestamp_s - self._t0
        if g.stage is not None:
            stage = np.asarray(g.stage, dtype=np.float64)[:2]
        elif self.stage is not None:
            stage = np.asarray(self.stage.read_position(), dtype=np.float64)[:2]
        else:
            stage = np.zeros(2)
        w, h = self.calibration.image_size
        if g.image.shape != (h, w):
            return Frame(index, t, "", stage, None,
                         f"image is {g.image.shape[1]}×{g.image.shape[0]}, the calibration "
                         f"is for {w}×{h}")
        if g.line_status is None:
            return Frame(index, t, "", stage, None,
                         "the frame carries no line status: which light was on is unknown "
                         "(enable ChunkModeActive / ChunkLineStatusAll)")
        light = "led" if g.line_status & self.light_mask else "laser"
        return Frame(index, t, light, stage, g.image)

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


class HarvestersGrabber:
    """A GenICam camera through ``harvesters`` (1.4 API: ``Harvester.add_file``,
    ``update``, ``create``, ``ImageAcquirer.start``/``fetch``). Not exercised by the test
    suite (no camera here); the session-side frame handling is, through
    :class:`CameraSource` with a scripted grabber."""

    def __init__(self, cti_file: str, device: int = 0) -> None:
        try:
            from harvesters.core import Harvester
        except ImportError as exc:  # the optional extra
            raise RuntimeError("the camera source needs harvesters: pip install "
                               "'seamteach[camera]'") from exc
        self._h = Harvester()
        self._h.add_file(cti_file)
        self._h.update()
        self._ia = self._h.create(device)
        nm = self._ia.remote_device.node_map
        if hasattr(nm, "ChunkModeActive"):
            nm.ChunkModeActive.value = True
        self._ia.start()

    def grab(self, timeout_s: float) -> Grabbed | None:
        try:
            with self._ia.fetch(timeout=timeout_s) as buffer:
                comp = buffer.payload.components[0]
                image = comp.data.reshape(comp.height, comp.width).copy()
                ts = float(buffer.timestamp_ns) * 1e-9
        except Exception as exc:  # harvesters raises genicam's TimeoutException
            if "Timeout" in type(exc).__name__:
                return None
            raise
        nm: Any = self._ia.remote_device.node_map
        status = int(nm.ChunkLineStatusAll.value) if hasattr(nm, "ChunkLineStatusAll") \
            else None
        return Grabbed(image, ts, status)

    def close(self) -> None:
        try:
            self._ia.stop()
            self._ia.destroy()
        finally:
            self._h.reset()
