"""Record a simulated open-loop run as a recording folder with ``ground_truth.json``."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from core.formats.recording import RecordingWriter
from core.sim.openloop import frames_for_range, open_loop_run
from core.sim.render import RenderParams
from core.sim.rig import SimRig, default_rig
from core.sim.sensor import SimFrame
from core.sim.workpieces import Workpiece
from core.teach.sources import FRAME_RATE_FPS, TRAVEL_SPEED_MM_MIN


@dataclass(frozen=True)
class RecordSummary:
    out: Path
    frames: int
    led_frames: int
    seam_frames: int  # LED frames in which the true seam is visible
    seconds: float  # recorded duration


def _px(points: np.ndarray) -> list[list[float]]:
    return np.round(points, 3).tolist()


def ground_truth_document(workpiece: Workpiece, rig: SimRig, frames: list[dict[str, Any]],
                          laser_frames: list[dict[str, Any]]) -> dict[str, Any]:
    """The ``ground_truth.json`` document (formats.md) with the twin's extra keys."""
    seam, normals = workpiece.seam_truth(spacing=0.02)
    doc: dict[str, Any] = {"name": workpiece.name}
    doc.update(workpiece.describe())
    doc.update({
        "seam": np.round(seam, 5).tolist(),
        "normals": np.round(normals, 6).tolist(),
        "frames": frames,
        "laser_frames": laser_frames,
        "laser_sigma_mm": rig.laser_sigma,
        "emitter_cam": rig.emitter_cam.tolist(),
    })
    return doc


def record(workpiece: Workpiece, out: str | Path, frames: int | None = None,
           speed_mm_min: float = TRAVEL_SPEED_MM_MIN, fps: float = FRAME_RATE_FPS, seed: int = 0,
           config: RenderParams | None = None, overwrite: bool = False,
           progress: Callable[[int, int], None] | None = None) -> RecordSummary:
    """Record ``frames`` frames (default: the whole teaching range) of an open-loop run.

    The folder appears at ``out`` only when complete. ``progress(done, total)`` is
    called after each frame.
    """
    total = frames if frames is not None else frames_for_range(workpiece, speed_mm_min, fps)
    rig = default_rig()
    calibration = rig.calibration()
    meta = {"speed_mm_min": speed_mm_min,
            "description": f"simulated open-loop run over '{workpiece.name}' "
                           f"({workpiece.material}, gap {workpiece.gap} mm, seed {seed})",
            "source": "seamteach simulator"}
    gt_frames: list[dict[str, Any]] = []
    gt_laser: list[dict[str, Any]] = []
    led = seam_frames = 0
    last: SimFrame | None = None
    with RecordingWriter(out, calibration, fps, meta, overwrite=overwrite) as writer:
        for done, frame in enumerate(open_loop_run(workpiece, total, speed_mm_min, fps, seed,
                                                   config=config, rig=rig), start=1):
            writer.add_frame(frame.image, frame.light, frame.t, frame.stage,
                             exposure_s=frame.exposure)
            entry: dict[str, Any] = {"index": frame.index, "seam_px": _px(frame.truth.seam_px),
                                     "stage_true": np.round(frame.stage_true, 6).tolist()}
            if frame.light == "led":
                led += 1
                seam_frames += len(frame.truth.seam_px) > 0
                gt_frames.append(entry)
            else:
                entry["stripes_px"] = [_px(s) for s in frame.truth.stripes_px]
                entry["stray_px"] = [list(s) for s in frame.truth.stray]
                gt_laser.append(entry)
            last = frame
            if progress is not None:
                progress(done, total)
        writer.write_json("ground_truth.json",
                          ground_truth_document(workpiece, rig, gt_frames, gt_laser))
    seconds = last.t if last is not None else 0.0
    return RecordSummary(Path(out), total, led, seam_frames, seconds)
