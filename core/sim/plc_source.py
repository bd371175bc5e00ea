"""The twin's camera on a stage steered over OPC UA (:class:`core.teach.sources.FrameSource`):
each frame is the camera trigger the PLC latched — rendered where the PLC's axis model
truly was at that trigger (its ``sim_true_*`` nodes), with the encoder's latched position
as the frame's stage position — and the tracker's corrections are written to the PLC.
The run begins by driving the axes to :func:`start_position`. A teaching session on it
runs closed loop through the real protocol: the simulated PLC (:mod:`core.sim.plc`), or
a PLC driving a real stage under a twin that knows the part."""

from __future__ import annotations

import math
import time
from typing import Literal

import numpy as np

from core.sim.openloop import start_stage
from core.sim.render import Renderer, RenderParams
from core.sim.rig import SimRig, default_rig
from core.sim.workpieces import Workpiece
from core.stage.opcua import OpcUaStage, StageError
from core.teach.sources import TRAVEL_SPEED_MM_MIN, Frame, SourceFailed


def start_position(workpiece: Workpiece, *, rig: SimRig | None = None,
                   lead_in_mm: float = 6.0) -> tuple[float, float]:
    """The stage position (sx, sy mm) a run over ``workpiece`` starts at: ``lead_in_mm``
    before its teaching range, the seam under the image centre (as the in-process twin
    starts, :class:`core.sim.source.SimulatedSource`)."""
    renderer = Renderer(rig or default_rig(), workpiece)
    s = start_stage(renderer, workpiece.y_range[0] - lead_in_mm)
    return float(s[0]), float(s[1])


class PlcTwinSource:
    """Frames of ``workpiece`` at the PLC's triggers (see the module). The stage must be
    connected; the run drives it to :func:`start_position`, travels at
    ``speed_mm_min`` and ends ``overrun_mm`` after the teaching range. A fault of the
    stage (:attr:`OpcUaStage.fault`) or no trigger for ``trigger_timeout_s`` ends the
    session with its reason (the path so far is kept)."""

    closed_loop = True

    def __init__(self, workpiece: Workpiece, stage: OpcUaStage, *,
                 speed_mm_min: float = TRAVEL_SPEED_MM_MIN, fps: float = 30.0, seed: int = 0,
                 rig: SimRig | None = None, config: RenderParams | None = None,
                 lead_in_mm: float = 6.0, overrun_mm: float = 6.0,
                 trigger_timeout_s: float = 2.0) -> None:
        self.rig = rig or default_rig()
        self.workpiece, self.stage = workpiece, stage
        self.calibration = self.rig.calibration()
        self.fps = float(fps)
        self.vy = -float(speed_mm_min) / 60.0  # the camera moves along +y
        self.name = f"simulated {workpiece.name} over OPC UA ({stage.options.endpoint})"
        self.renderer = Renderer(self.rig, workpiece, config, seed=seed)
        self._rng = np.random.default_rng([seed, 7])
        start = start_position(workpiece, rig=self.rig, lead_in_mm=lead_in_mm)
        self._start_at = start
        self._end_sy = start[1] - (workpiece.y_range[1] - workpiece.y_range[0] + lead_in_mm
                                   + overrun_mm)
        self._timeout = trigger_timeout_s
        self._last: int | None = None
        self._previous: tuple[float, float, float] | None = None
        self._t0: float | None = None
        self._frame_time: float | None = None
        self._started = False
        self._closed = False
        #: each frame's latched position less the axis model's truth (travel, cross mm)
        self.latch_errors: list[tuple[float, float]] = []
        #: image → setpoint (s): from a frame's image ready (rendered, where a camera's
        #: would have arrived) to its correction acknowledged by the PLC — seamteach's own
        #: part of the frame → setpoint latency (the stage's ``latencies_s``: from the
        #: trigger, the twin's render standing in for the camera's exposure and transfer)
        self.own_latencies_s: list[float] = []
        self._image_time: float | None = None
        #: the planned cross position (mm), when (latch time, s), at what velocity (mm/s)
        self._cross_target: tuple[float, float, float] | None = None
        self._latched_cross = 0.0

    def _start(self) -> None:
        try:
            self.stage.move_to(*self._start_at)
            self.stage.start_travel(self.vy)
        except StageError as exc:
            raise SourceFailed(f"the stage did not start: {exc}") from None
        self._started = True

    def read(self) -> Frame | None:
        if self._closed:
            return None
        if not self._started:
            self._start()
        # the newest trigger, as a camera that keeps only its latest image delivers it:
        # the ones a slow reader missed are lost frames, never a growing delay
        latch = self.stage.next_latch(self._last, self._timeout, newest=True)
        if latch is None:
            raise SourceFailed(self.stage.fault or f"no camera trigger from the PLC in "
                               f"{self._timeout:g} s")
        if self.stage.fault:
            raise SourceFailed(self.stage.fault)
        lost = 0 if self._last is None else latch.counter - self._last - 1
        self._last = latch.counter
        true_sx, true_sy = latch.true_cross, latch.true_travel
        self.latch_errors.append((latch.travel - true_sy, latch.cross - true_sx))
        if not (math.isfinite(true_sx) and math.isfinite(true_sy)):
            raise SourceFailed("the PLC gives no true position (sim_true_* nodes): the twin "
                               "renders only on the simulated PLC")
        if true_sy < self._end_sy:
            return None
        velocity = np.array([0.0, self.vy])
        if self._previous is not None and latch.time > self._previous[2]:
            dt = latch.time - self._previous[2]
            velocity = np.array([(true_sx - self._previous[0]) / dt,
                                 (true_sy - self._previous[1]) / dt])
        self._previous = (true_sx, true_sy, latch.time)
        if self._t0 is None:
            self._t0 = latch.time
        light: Literal["led", "laser"] = "led" if latch.counter % 2 == 0 else "laser"
        image, _ = self.renderer.render(light, np.array([true_sx, true_sy]), velocity,
                                        self._rng)
        self._frame_time = latch.time
        self._latched_cross = latch.cross
        self._image_time = time.time()
        return Frame(latch.counter, latch.time - self._t0, light,
                     np.array([latch.cross, latch.travel]), image, lost=lost)

    def command_velocity(self, vx_mm_s: float, vy_mm_s: float | None = None) -> None:
        """The cross correction to the PLC (the travel speed stays the run's; a zero
        command after the run is a stop)."""
        if vy_mm_s == 0.0 and vx_mm_s == 0.0:
            try:
                self.stage.stop()
            except StageError:
                pass  # (the connection is gone: the PLC's watchdog stops the axes)
            return
        value = vx_mm_s
        if self.stage.options.node_map.cross_mode == "position":
            value = self._cross_position(vx_mm_s)
        try:
            self.stage.command_cross(value, frame_time=self._frame_time)
            if self._image_time is not None:
                self.own_latencies_s.append(time.time() - self._image_time)
        except StageError as exc:
            raise SourceFailed(f"the correction could not be written: {exc}") from None

    def _cross_position(self, vx_mm_s: float) -> float:
        """The tracker's velocity as a position setpoint: the planned position (from the
        cross position latched at the first correction, moved at each correction's
        velocity until the next, by their frames' latch times) plus this one's velocity
        over an LED frame period (where the axis is to be at the next correction)."""
        now = self._frame_time or 0.0
        planned, then, v = self._cross_target or (self._latched_cross, now, 0.0)
        planned += v * max(0.0, now - then)
        self._cross_target = (planned, now, vx_mm_s)
        return planned + vx_mm_s * 2.0 / self.fps

    def at_limit(self) -> bool:
        return False  # (the PLC's soft limits fault: read() ends with its reason)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:  # stopped and disabled: the PLC's watchdog then has nothing to guard
            self.stage.stop()
            self.stage.enable(False)
        except StageError:
            pass  # (the connection is gone: the PLC's watchdog stops the axes)
