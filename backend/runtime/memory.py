"""The server process's memory: glibc's allocator kept from hoarding.

A shift of mixed load (sessions, saves, exports, comparisons, on the event loop and on
AnyIO's 40 worker threads) made the server's resident memory climb round after round
(``bench/soak.py``) while Python's own allocations stayed flat (the allocated blocks and
the object count): glibc gives each thread that allocates an arena of its own (up to 8
per core; 11 after a short load on 2 cores, ``tests/backend/test_memory.py``) and
returns little of a fragmented arena to the system. :func:`limit_arenas` caps the arenas (as
``MALLOC_ARENA_MAX`` would, set for the arenas made from then on) and :class:`Trimmer`
hands free pages back every few seconds (``malloc_trim``). Elsewhere than glibc both do
nothing."""

from __future__ import annotations

import ctypes
import functools
import logging
import threading

log = logging.getLogger("seamteach.memory")
_M_ARENA_MAX = -8  # glibc's mallopt parameter


@functools.cache
def _libc() -> ctypes.CDLL | None:
    try:
        libc = ctypes.CDLL("libc.so.6")
        libc.malloc_trim  # noqa: B018 (glibc's: absent elsewhere)
    except (OSError, AttributeError):
        return None
    return libc


def limit_arenas(count: int = 2) -> bool:
    """At most ``count`` malloc arenas from now on; whether glibc took it."""
    libc = _libc()
    return bool(libc is not None and libc.mallopt(_M_ARENA_MAX, count) == 1)


def trim() -> bool:
    """Return free heap pages to the system; whether any were."""
    libc = _libc()
    return bool(libc is not None and libc.malloc_trim(0))


class Trimmer:
    """A daemon thread calling :func:`trim` every ``interval_s`` until :meth:`stop`."""

    def __init__(self, interval_s: float = 5.0) -> None:
        self.interval_s = interval_s
        self.trims = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="seamteach-trim", daemon=True)

    def start(self) -> Trimmer:
        if _libc() is not None:
            self._thread.start()
        return self

    def _run(self) -> None:
        while not self._stop.wait(self.interval_s):
            try:
                trim()
                self.trims += 1
            except Exception:  # never the server's concern
                log.exception("malloc_trim failed")
                return

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(2.0)
