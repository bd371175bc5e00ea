"""The twin running live: a worker thread that captures frames at the frame rate.

The newest LED and laser frames are kept in a :class:`core.teach.preview.LatestFrames`
holder; readers get the latest state without ever blocking the worker (a slow viewer skips
frames, it never builds a backlog). The run repeats the workpiece's open-loop pass until
stopped.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from core.sim.openloop import open_loop_run
from core.sim.workpieces import Workpiece
from core.teach.preview import WatchedPreview
from core.teach.sources import FRAME_RATE_FPS, TRAVEL_SPEED_MM_MIN, Frame


class LiveSimulation(WatchedPreview):
    """Capture frames of ``workpiece`` in a worker thread, paced at ``fps`` in real time
    (or as fast as rendering allows when the machine cannot keep up) — only while someone
    watches (:class:`core.teach.preview.WatchedPreview`)."""

    kind = "simulated"

    def __init__(self, workpiece: Workpiece, fps: float = FRAME_RATE_FPS, seed: int = 0,
                 speed_mm_min: float = TRAVEL_SPEED_MM_MIN, *,
                 clock: Callable[[], float] = time.monotonic) -> None:
        super().__init__(clock=clock)
        self.workpiece = workpiece
        self.fps = fps
        self.seed = seed
        self.speed = speed_mm_min

    def _run(self) -> None:
        passes = 0
        try:
            while not self._stop.is_set():
                start = time.monotonic()
                for frame in open_loop_run(self.workpiece, speed_mm_min=self.speed, fps=self.fps,
                                           seed=self.seed + passes):
                    start += self._wait_for_watchers()  # (renders the next frame lazily)
                    if self._stop.is_set():
                        return
                    self.latest.put(Frame(frame.index, frame.t, frame.light, frame.stage,
                                          frame.image), passes)
                    delay = start + frame.t + 1.0 / self.fps - time.monotonic()
                    if delay > 0:
                        self._stop.wait(delay)
                passes += 1
        except Exception as exc:  # reported to readers, never lost silently
            self.latest.fail(f"{type(exc).__name__}: {exc}")
