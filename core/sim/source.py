"""The digital twin as a frame source (:class:`core.teach.sources.FrameSource`): the
simulated sensor and stage in closed loop."""

from __future__ import annotations

import time

from core.sim.openloop import start_stage
from core.sim.render import RenderParams
from core.sim.rig import SimRig, default_rig
from core.sim.sensor import SimFrame, SimSensor
from core.sim.stage import SimStage
from core.sim.texture import AlbedoMap
from core.sim.workpieces import Workpiece
from core.teach.sources import FRAME_RATE_FPS, TRAVEL_SPEED_MM_MIN, Frame


class SimulatedSource:
    """The digital twin in closed loop: the commanded velocities move the simulated
    stage; the run starts ``lead_in_mm`` before the workpiece's teaching range with the
    seam centred under the camera and ends ``overrun_mm`` after it (or at a travel
    limit), so that the taught path covers the whole range.

    ``albedo``: the workpiece's texture, if already made (:func:`core.sim.texture.make_albedo`
    of this workpiece: another twin of it, at another speed, say).

    ``realtime``: frames are delivered at the frame rate when the machine keeps up;
    otherwise (or with ``realtime=False``) simulated time advances one frame period per
    frame and no frame is ever skipped.
    """

    closed_loop = True

    def __init__(self, workpiece: Workpiece, fps: float = FRAME_RATE_FPS,
                 speed_mm_min: float = TRAVEL_SPEED_MM_MIN, seed: int = 0, realtime: bool = False,
                 rig: SimRig | None = None,
                 start_offset_mm: float = 0.0, lead_in_mm: float = 6.0,
                 overrun_mm: float = 6.0, config: RenderParams | None = None,
                 albedo: AlbedoMap | None = None) -> None:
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
                                config=config, albedo=albedo)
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
        #: the newest frame as the simulator captured it, with its ground truth
        self.last: SimFrame | None = None

    def past_end(self) -> bool:
        """The stage has travelled past the end of the run (``overrun_mm`` after the
        workpiece's teaching range)."""
        return bool(self.stage.true_position[1] < self._end_sy)

    def read(self) -> Frame | None:
        if self._closed or self.past_end():
            return None
        if self.realtime:
            delay = self._t0 + self.stage.time - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        f = self.last = self.sensor.grab()
        return Frame(f.index, f.t, f.light, f.stage.copy(), f.image)

    def command_velocity(self, vx_mm_s: float, vy_mm_s: float | None = None) -> None:
        """x from the tracker; y stays at the teaching speed unless given."""
        self.stage.command_velocity(vx_mm_s, self.vy if vy_mm_s is None else vy_mm_s)

    def at_limit(self) -> bool:
        return any(self.stage.at_limit)

    def close(self) -> None:
        self._closed = True
