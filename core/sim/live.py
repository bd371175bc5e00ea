"""The twin running live: a worker thread that captures frames at the frame rate.

The newest LED and laser frames are kept in a
:class:`core.teach.preview.LatestFrames` holder; readers get
the latest state without ever blocking the worker (a slow viewer skips frames, it never
builds a backlog). The run repeats the workpiece's open-loop pass until stopped.
"""

from __future__ import annotations

import threading
import time

from core.sim.openloop import open_loop_run
from core.sim.workpieces import Workpiece
from core.teach.preview import LatestFrames
from core.teach.sources import Frame


class LiveSimulation:
    """Capture frames of ``workpiece`` in a worker thread, paced at ``fps`` in real time
    (or as fast as rendering allows when the machine cannot keep up) — only while someone
    watches: :meth:`watch` keeps it rendering for a few seconds; unwatched it sleeps (an
    idle server costs nothing)."""

    def __init__(self, workpiece: Workpiece, fps: float = 30.0, seed: int = 0,
                 speed_mm_min: float = 2300.0) -> None:
        self.workpiece = workpiece
        self.fps = fps
        self.seed = seed
        self.speed = speed_mm_min
        self.latest = LatestFrames()
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._watched_until = 0.0
        self._thread: threading.Thread | None = None

    def watch(self, seconds: float = 5.0) -> None:
        """Someone looks at the preview: render for the next ``seconds``."""
        self._watched_until = max(self._watched_until, time.monotonic() + seconds)
        self._wake.set()

    @property
    def watched(self) -> bool:
        return time.monotonic() < self._watched_until

    def _wait_for_watchers(self) -> float:
        """Sleep while nobody watches; the seconds slept."""
        slept = 0.0
        while not self.watched and not self._stop.is_set():
            self._wake.clear()
            t0 = time.monotonic()
            self._wake.wait(0.5)
            slept += time.monotonic() - t0
        return slept

    def start(self) -> None:
        if self._thread is not None and self._thread.is_alive():
            if not self._stop.is_set():
                return  # running
            self._thread.join(5.0)  # asked to stop without waiting: let it end first
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="seamteach-sim", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 2.0) -> None:
        """Ask the worker to stop and wait up to ``timeout`` s for it (0: return at once;
        :meth:`start` waits for a worker still ending)."""
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout)
            if not self._thread.is_alive():
                self._thread = None

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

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
