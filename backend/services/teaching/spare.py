"""A simulated sensor process spawned ahead of use: its imports happen while nobody waits,
so a simulated session starts at once (``bench/start.py``)."""

from __future__ import annotations

import threading
from typing import Any

from core.sim.remote import SensorProcess, twin_key


class SpareSensor:
    """At most one spare process; thread-safe. Nothing is spawned until :meth:`keep`."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.process: SensorProcess | None = None
        self.kept = False  # keep a spare ready (the server's warm start)
        self._closed = False  # the server is shutting down: no spare from now on
        #: the twin the next simulated session is expected to ask for (workpiece, the
        #: sensor's arguments): the newest session's or the operator's set-up; a spare
        #: builds it ahead
        self.expected: tuple[Any, dict[str, Any]] | None = None
        self._expected_key: bytes | None = None

    def keep(self) -> None:
        """Keep a spare ready from now on (one is spawned now)."""
        self.kept = True
        self._spawn()

    def expect(self, workpiece: Any, **kwargs: Any) -> None:
        """The twin the next simulated session will likely ask for: the one just asked
        for (an operator re-teaches the same part), or the one the operator has just set
        up. A spare that is waiting builds it now (if it is not the one it has)."""
        with self._lock:
            key = twin_key(workpiece, kwargs)
            if key == self._expected_key:
                return
            self.expected, self._expected_key = (workpiece, kwargs), key
            if self.process is not None:
                self.process.prepare(workpiece, **kwargs)

    def _spawn(self) -> None:
        with self._lock:
            if self.process is None and not self._closed:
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

    def refill(self, delay_s: float = 0.0) -> None:
        """A new spare after one was used (when kept), spawned ``delay_s`` from now in the
        background (while a session runs: ready before the operator's next start); a
        failed spawn only makes the next start slower."""
        if not self.kept or self.process is not None or self._closed:
            return

        def spawn() -> None:
            try:
                self._spawn()
            except Exception:
                pass

        if delay_s <= 0:
            spawn()
            return
        timer = threading.Timer(delay_s, spawn)
        timer.daemon = True
        timer.name = "seamteach-spare"
        timer.start()

    def close(self) -> None:
        """End the spare process (the server is shutting down); none is spawned after
        (a refill timer that fires later does nothing)."""
        with self._lock:
            self._closed, self.kept = True, False
            spare, self.process = self.process, None
        if spare is not None:
            spare.close()
