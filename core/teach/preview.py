"""The idle sensor's picture: the newest frame of each light, held for readers that must
never block the writer (a slow viewer skips frames, it never builds a backlog)."""

from __future__ import annotations

import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass

from core.teach.sources import Frame


@dataclass(frozen=True)
class PreviewState:
    """Snapshot: the newest ``led`` and ``laser`` frames (None before the first), frames
    captured, passes completed over the part, and the reason if the preview failed."""

    led: Frame | None
    laser: Frame | None
    frames: int
    passes: int
    error: str | None


class LatestFrames:
    """Thread-safe holder of the newest frame per light (the writer never waits long)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._state = PreviewState(None, None, 0, 0, None)

    def put(self, frame: Frame, passes: int) -> None:
        with self._lock:
            s = self._state
            self._state = PreviewState(frame if frame.light == "led" else s.led,
                                       frame if frame.light == "laser" else s.laser,
                                       s.frames + 1, passes, None)

    def fail(self, reason: str) -> None:
        with self._lock:
            s = self._state
            self._state = PreviewState(s.led, s.laser, s.frames, s.passes, reason)

    def get(self) -> PreviewState:
        with self._lock:
            return self._state


class WatchedPreview(ABC):
    """A worker thread that runs only while someone watches: :meth:`watch` keeps it
    capturing for a few seconds; unwatched it sleeps (an idle server costs nothing, and a
    camera is released). Subclasses implement :meth:`_run`, calling
    :meth:`_wait_for_watchers` between frames and ending when ``_stop`` is set."""

    #: what the preview shows, for status displays ("simulated", "basler")
    kind = "none"

    def __init__(self, *, clock: Callable[[], float] = time.monotonic) -> None:
        self.latest = LatestFrames()
        #: what a watch's seconds are counted on (tests drive their own)
        self.clock = clock
        #: times the worker went to sleep for want of watchers
        self.pauses = 0
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._watched_until = 0.0
        self._thread: threading.Thread | None = None

    def watch(self, seconds: float = 5.0) -> None:
        """Someone looks at the preview: capture for the next ``seconds``."""
        self._watched_until = max(self._watched_until, self.clock() + seconds)
        self._wake.set()

    @property
    def watched(self) -> bool:
        return self.clock() < self._watched_until

    def _wait_for_watchers(self) -> float:
        """Sleep while nobody watches; the seconds slept."""
        slept = 0.0
        if not self.watched and not self._stop.is_set():
            self.pauses += 1
        while not self.watched and not self._stop.is_set():
            self._idle()
            self._wake.clear()
            t0 = time.monotonic()
            self._wake.wait(0.5)
            slept += time.monotonic() - t0
        return slept

    def _idle(self) -> None:  # noqa: B027 (a hook: most previews hold nothing)
        """Called while nobody watches (a camera preview releases its camera)."""

    def start(self) -> None:
        if self._thread is not None and self._thread.is_alive():
            if not self._stop.is_set():
                return  # running
            self._thread.join(5.0)  # asked to stop without waiting: let it end first
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name=f"seamteach-{self.kind}",
                                        daemon=True)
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

    @abstractmethod
    def _run(self) -> None:
        """The worker: capture into :attr:`latest` until ``_stop`` is set."""
