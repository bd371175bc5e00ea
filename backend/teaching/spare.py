"""A simulated sensor process spawned ahead of use: its imports happen while nobody waits,
so a simulated session starts at once (``bench/start.py``)."""

from __future__ import annotations

import threading
from typing import Any

from core.sim.remote import SensorProcess


class SpareSensor:
    """At most one spare process; thread-safe. Nothing is spawned until :meth:`keep`."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.process: SensorProcess | None = None
        self.kept = False  # keep a spare ready (the server's warm start)
        #: the twin the next simulated session is expected to ask for (workpiece, the
        #: sensor's arguments): the newest session's; a spare builds it ahead
        self.expected: tuple[Any, dict[str, Any]] | None = None

    def keep(self) -> None:
        """Keep a spare ready from now on (one is spawned now)."""
        self.kept = True
        self._spawn()

    def expect(self, workpiece: Any, **kwargs: Any) -> None:
        """The twin the next simulated session will likely ask for (the one just asked
        for: an operator re-teaches the same part)."""
        self.expected = (workpiece, kwargs)

    def _spawn(self) -> None:
        with self._lock:
            if self.process is None:
                self.process = SensorProcess()
                if self.expected is not None:
                    self.process.prepare(self.expected[0], **self.expected[1])

    def take(self) -> SensorProcess | None:
        """The spare, if one is alive (it is the caller's now), else None."""
        with self._lock:
            spare, self.process = self.process, None
        if spare is not None and not spare.proc.is_alive():
            spare = None
        return spare

    def refill(self) -> None:
        """A new spare after one was used (when kept); a failed spawn only makes the next
        start slower."""
        if self.kept and self.process is None:
            try:
                self._spawn()
            except Exception:
                pass

    def close(self) -> None:
        """End the spare process (the server is shutting down)."""
        with self._lock:
            spare, self.process = self.process, None
        if spare is not None:
            spare.close()
