"""The idle sensor's picture: the newest frame of each light, held for readers that must
never block the writer (a slow viewer skips frames, it never builds a backlog)."""

from __future__ import annotations

import threading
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
