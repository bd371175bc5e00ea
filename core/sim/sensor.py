"""The simulated sensor: camera + alternating lights + stage, frame by frame.

As in the paper, the camera's output line toggles at the end of each exposure and
switches between the LED and the laser, so frame k is lit by the LED when
``(k + phase)`` is even and by the laser otherwise. Each frame carries its exposure
instant, the stage's encoder position at that instant and its exact ground truth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from core.sim.render import FrameTruth, Light, Renderer, RenderParams
from core.sim.rig import SimRig, default_rig
from core.sim.stage import SimStage
from core.sim.texture import AlbedoMap
from core.sim.workpieces import Workpiece
from core.teach.sources import FRAME_RATE_FPS


@dataclass(frozen=True)
class SimFrame:
    """One captured frame.

    ``t``: mid-exposure instant (s); ``stage``: encoder readout [sx, sy] (mm) at ``t``;
    ``stage_true``: the exact position the picture was rendered at; ``image``: H×W uint8.
    """

    index: int
    t: float
    light: Light
    exposure: float
    stage: NDArray[np.float64]
    stage_true: NDArray[np.float64]
    image: NDArray[np.uint8]
    truth: FrameTruth


class SimSensor:
    """Digital twin of the sensor head looking at ``workpiece`` on ``stage``.

    :meth:`grab` renders the current frame and then lets one frame period pass, during
    which the stage moves with whatever velocity was last commanded.
    """

    def __init__(self, workpiece: Workpiece, stage: SimStage, rig: SimRig | None = None,
                 fps: float = FRAME_RATE_FPS, phase: int = 0, config: RenderParams | None = None,
                 seed: int = 0, albedo: AlbedoMap | None = None) -> None:
        if fps <= 0:
            raise ValueError("fps must be positive")
        self.rig = rig or default_rig()
        self.workpiece = workpiece
        self.stage = stage
        self.fps = float(fps)
        self.phase = int(phase)
        self.seed = int(seed)
        self.renderer = Renderer(self.rig, workpiece, config, seed=seed, albedo=albedo)
        self.index = 0

    def light_of(self, index: int) -> Light:
        """The light that is on during frame ``index``."""
        return "led" if (index + self.phase) % 2 == 0 else "laser"

    def grab(self) -> SimFrame:
        """Capture the next frame, then advance the stage by one frame period."""
        frame = self.capture()
        self.stage.advance(1.0 / self.fps)
        return frame

    def capture(self) -> SimFrame:
        """Render the next frame at the stage's current position (the stage does not
        move: :meth:`grab` = capture + one frame period of motion)."""
        k = self.index
        light = self.light_of(k)
        cfg = self.renderer.cfg
        exposure = cfg.led_exposure if light == "led" else cfg.laser_exposure
        rng = np.random.default_rng([self.seed, k])
        stage_true = self.stage.true_position
        image, truth = self.renderer.render(light, stage_true, self.stage.velocity, rng)
        frame = SimFrame(k, self.stage.time, light, exposure, self.stage.read_encoders(),
                         stage_true, image, truth)
        self.index += 1
        return frame
