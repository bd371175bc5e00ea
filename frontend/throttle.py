"""How often the console sends a live element to the browsers: the one rate limit of the
panels (images, figures) and of the shared scene (path, cloud, stage)."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping


class Throttle:
    """At most one send of ``key`` every ``intervals[key]`` seconds (keys without an
    interval: always); ``clock`` is driven in tests. The caller sends the newest value the
    next time :meth:`due` allows it, so nothing is lost but the frames in between."""

    def __init__(self, intervals: Mapping[str, float], *,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.intervals = dict(intervals)
        self.clock = clock
        self._sent_at: dict[str, float] = {}

    def due(self, key: str, *, urgent: bool = False) -> bool:
        """May ``key`` be sent now? ``urgent`` (the end of a session, idle): yes, at once.
        A yes counts as sent now."""
        now = self.clock()
        if not urgent and now - self._sent_at.get(key, -1e18) < self.intervals.get(key, 0.0):
            return False
        self._sent_at[key] = now
        return True
