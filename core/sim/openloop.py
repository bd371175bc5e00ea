"""An open-loop teaching run: the stage follows a pre-planned, seam-following path.

The plan keeps the true seam near the image centre row with a small, smooth tracking
error, as a well-tuned tracker would; it is what ``seamteach record`` captures and what
later stages (vision, teaching) are scored on.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from numpy.typing import NDArray

from core.geometry import transforms
from core.sim.render import Renderer, RenderParams
from core.sim.rig import SimRig
from core.sim.sensor import SimFrame, SimSensor
from core.sim.stage import SimStage
from core.sim.workpieces import Workpiece
from core.teach.sources import FRAME_RATE_FPS, TRAVEL_SPEED_MM_MIN


def centring_sx(renderer: Renderer, stage: NDArray[np.float64], iterations: int = 3) -> float:
    """Stage x (mm) that puts the true seam on the image centre row at the centre column,
    for the given stage y. NaN when the seam is not in view."""
    cam = renderer.rig.camera
    s = np.array(stage, dtype=np.float64)
    for _ in range(iterations):
        seam = renderer.seam_pixels(s)
        if len(seam) < 2 or not seam[0, 0] <= cam.cx <= seam[-1, 0]:
            return float("nan")
        v = float(np.interp(cam.cx, seam[:, 0], seam[:, 1]))
        # camera y runs along world +x: moving the workpiece by +δ moves the seam
        # down the image by δ / (pixel footprint)
        px_mm = float(renderer.rig.T_world_camera[2, 3]) / cam.fy
        s[0] -= (v - cam.cy) * px_mm
    return float(s[0])


def start_stage(renderer: Renderer, y_work: float) -> NDArray[np.float64]:
    """Stage position that puts the camera centre over workpiece y = ``y_work``, seam
    centred."""
    T_wc = renderer.rig.T_world_camera
    seam_work = transforms.apply(renderer.wp.T_work_part,
                                 renderer.wp.part.seam_points(np.array([y_work])))[0]
    s = np.array([T_wc[0, 3] - seam_work[0], T_wc[1, 3] - y_work])
    # where the optical axis meets the surface shifts with tilt and height: correct y
    for _ in range(3):
        T_pc = renderer.T_part_camera(s)
        centre_part = renderer.intersect(T_pc[:3, 3], T_pc[:3, :3] @ np.array([0.0, 0.0, 1.0]))
        centre_work = transforms.apply(renderer.wp.T_work_part, centre_part)
        s[1] += centre_work[1] - y_work
        sx = centring_sx(renderer, s)
        if np.isfinite(sx):
            s[0] = sx
    return s


def frames_for_range(workpiece: Workpiece, speed_mm_min: float, fps: float) -> int:
    """Number of frames that carries the camera across the workpiece's teaching range."""
    y0, y1 = workpiece.y_range
    step = speed_mm_min / 60.0 / fps
    return int(np.ceil((y1 - y0) / step)) + 1


def open_loop_run(workpiece: Workpiece, frames: int | None = None,
                  speed_mm_min: float = TRAVEL_SPEED_MM_MIN, fps: float = FRAME_RATE_FPS,
                  seed: int = 0,
                  tracking_error: float = 0.08,
                  config: RenderParams | None = None, phase: int = 0,
                  rig: SimRig | None = None) -> Iterator[SimFrame]:
    """Yield ``frames`` frames (default: the whole teaching range) of an open-loop run.

    The stage travels along −y at ``speed_mm_min`` (the camera moves along +y over the
    workpiece) and x follows the planned seam-centring position plus a smooth error of
    about ``tracking_error`` mm, through the stage's acceleration limits.
    """
    if speed_mm_min <= 0 or fps <= 0:
        raise ValueError("speed and fps must be positive")
    n = frames if frames is not None else frames_for_range(workpiece, speed_mm_min, fps)
    if n <= 0:
        raise ValueError("frames must be positive")
    stage = SimStage()
    sensor = SimSensor(workpiece, stage, rig=rig, fps=fps, config=config, seed=seed,
                       phase=phase)
    renderer = sensor.renderer
    start = start_stage(renderer, workpiece.y_range[0])
    stage.axes[0].position, stage.axes[1].position = float(start[0]), float(start[1])
    vy = -speed_mm_min / 60.0
    stage.axes[1].velocity = vy
    rng = np.random.default_rng([seed, 12345])
    periods = rng.uniform(0.9, 1.6, 2)
    phases = rng.uniform(0, 2 * np.pi, 2)
    dt = 1.0 / fps
    last_sx = float(start[0])

    def error(t: float) -> float:
        return tracking_error * (0.7 * np.sin(2 * np.pi * t / periods[0] + phases[0])
                                 + 0.3 * np.sin(2 * np.pi * t / periods[1] + phases[1]))

    for _ in range(n):
        t_next = stage.time + dt
        s_next = np.array([stage.true_position[0], stage.true_position[1] + vy * dt])
        sx = centring_sx(renderer, s_next)
        if not np.isfinite(sx):
            sx = last_sx  # seam out of view (past its end): hold x
        last_sx = sx
        target = sx + error(t_next)
        stage.command_velocity((target - stage.true_position[0]) / dt, vy)
        yield sensor.grab()
