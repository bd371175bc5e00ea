"""What the server shows between sessions: the simulated twin, or the live picture of the
camera selected for the next job (``PUT /api/camera``) with its exposures and gain."""

from __future__ import annotations

import threading
from collections.abc import Callable

from backend.schemas import BaslerSourceSpec
from core.camera.preview import CameraPreview
from core.sim.live import LiveSimulation
from core.sim.workpieces import Workpiece
from core.teach.preview import LatestFrames, WatchedPreview


class IdleSensor:
    """The idle preview: :attr:`sim` unless a camera is selected (see the module). The
    teaching service pauses it during a session (:meth:`stop`, :meth:`start`)."""

    def __init__(self, sim: LiveSimulation, enabled: bool = True) -> None:
        self.sim, self.enabled = sim, enabled
        self.selected: BaslerSourceSpec | None = None
        self._camera: CameraPreview | None = None
        self._lock = threading.Lock()
        self._paused = False

    @property
    def current(self) -> WatchedPreview:
        return self._camera if self._camera is not None else self.sim

    @property
    def kind(self) -> str:
        return self.current.kind

    @property
    def workpiece(self) -> Workpiece | None:
        """The simulated part under the idle sensor (None: a camera's real part)."""
        return self.sim.workpiece if self._camera is None else None

    @property
    def latest(self) -> LatestFrames:
        return self.current.latest

    @property
    def running(self) -> bool:
        return self.current.running

    def watch(self, seconds: float = 5.0) -> None:
        self.current.watch(seconds)

    def start(self) -> None:
        with self._lock:
            self._paused = False
            if self.enabled:
                self.current.start()

    def stop(self, timeout: float = 2.0) -> None:
        """Pause the preview (a session starts: a camera is released once its worker
        ends, within ``timeout``)."""
        with self._lock:
            self._paused = True
        self.current.stop(timeout)

    def select(self, spec: BaslerSourceSpec | None,
               preview: Callable[[BaslerSourceSpec], CameraPreview]) -> None:
        """Show ``spec``'s camera (None: the simulated twin again) from now on; the old
        preview is stopped first (its camera released)."""
        camera = None if spec is None else preview(spec)  # (refused: nothing changes)
        with self._lock:
            self.current.stop(5.0)
            self.selected, self._camera = spec, camera
            if self.enabled and not self._paused:
                self.current.start()
