"""Heavy work — program checks, exports, inspections, reports, SPC, comparisons — admitted,
bounded and killable.

Every heavy request goes through one admission (:class:`HeavyLimits`: :data:`PER_CLIENT`
at once per client address, :data:`OVERALL` in all; beyond that 429 with ``Retry-After``)
and runs in a warm worker process of its own (:class:`Workers`), never in the server's:

- the live session's threads never share a GIL with it, and the worker runs at ``nice`` 19
  (the operating system serves it last);
- it is killed the moment its client goes away (the request handler polls every
  :data:`POLL_S`), when its resident memory passes ``memory_limit_mb`` or its time
  ``time_limit_s`` (:class:`TooHeavy`): nothing a client asks for outlives it or holds
  more than the limits;
- a killed or bloated worker is replaced by a fresh one in the background, so the next
  request does not wait for the imports.

A worker also ends by itself when the server's process is gone (core.children).
"""

from __future__ import annotations

import atexit
import contextlib
import importlib
import logging
import multiprocessing
import os
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

from core.children import end_with_parent

log = logging.getLogger("seamteach.offload")

#: heavy requests at once: per client address, and in all
PER_CLIENT, OVERALL = 1, 2
#: a heavy request's worker is killed above this resident memory (MiB) or time (s)
MEMORY_LIMIT_MB, TIME_LIMIT_S = 1536, 600.0
#: how often a running request checks its client, its memory and its time (s)
POLL_S = 0.1
#: a worker that holds more than this after a job (MiB) is replaced (arenas never shrink)
RECYCLE_MB = 600
#: what a worker imports while nobody waits (so the first request does not)
PRELOAD = ("backend.services.library", "backend.services.inspection", "backend.reports")


class Busy(Exception):
    """Too many heavy requests at once (of this client, or in all)."""


class Cancelled(Exception):
    """The client went away: the work was stopped."""


class TooHeavy(Exception):
    """The work passed the memory or time limit and was stopped."""


class HeavyLimits:
    """Counts the heavy requests running, per client address and in all."""

    def __init__(self, per_client: int = PER_CLIENT, overall: int = OVERALL) -> None:
        self.per_client, self.overall = per_client, overall
        self._lock = threading.Lock()
        self._running: dict[str, int] = {}

    @contextlib.contextmanager
    def admit(self, client: str) -> Iterator[None]:
        """Hold a slot for ``client`` while the block runs; :class:`Busy` if none."""
        with self._lock:
            if self._running.get(client, 0) >= self.per_client:
                raise Busy(f"this client already has {self.per_client} heavy request(s) "
                           "running: wait for it")
            if sum(self._running.values()) >= self.overall:
                raise Busy(f"{self.overall} heavy requests are running: try again shortly")
            self._running[client] = self._running.get(client, 0) + 1
        try:
            yield
        finally:
            with self._lock:
                self._running[client] -= 1
                if not self._running[client]:
                    del self._running[client]

    @property
    def running(self) -> int:
        with self._lock:
            return sum(self._running.values())


def _serve(conn: Any, preload: tuple[str, ...]) -> None:
    end_with_parent()
    with contextlib.suppress(OSError):
        os.nice(19)  # the live session comes first
    for name in preload:
        with contextlib.suppress(Exception):  # (a failure shows in the job that needs it)
            importlib.import_module(name)
    try:
        conn.send(("ready", None))
        while True:
            msg = conn.recv()
            if msg[0] != "job":
                return
            _, job, args = msg
            conn.send(("started", None))  # (the time limit counts from here)
            try:
                result: tuple[str, Any] = ("ok", job(*args))
            except Exception as exc:  # sent back, raised in the server
                result = ("error", exc)
            try:
                conn.send(result)
            except Exception as exc:  # (an exception or result that does not pickle)
                conn.send(("error", RuntimeError(f"{type(exc).__name__}: {exc}")))
    except (EOFError, OSError):
        return  # the server closed the pipe


def resident_mb(pid: int) -> float:
    """The resident memory of process ``pid`` (MiB; 0 where /proc cannot tell)."""
    try:
        with open(f"/proc/{pid}/statm", "rb") as f:
            pages = int(f.read().split()[1])
    except (OSError, ValueError, IndexError):
        return 0.0
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


class _Worker:
    def __init__(self, preload: tuple[str, ...]) -> None:
        ctx = multiprocessing.get_context("spawn")
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(target=_serve, args=(child, preload), daemon=True,
                                   name="seamteach-heavy")
        self.process.start()
        child.close()
        self.ready = False  # it has done its imports

    def kill(self) -> None:
        if self.process.is_alive():
            self.process.kill()
        self.process.join(5)
        self.conn.close()

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self.conn.send(("close",))
        self.process.join(2)
        self.kill()


class Workers:
    """Warm worker processes for heavy work: one per request running (at most
    :data:`OVERALL` are kept idle). Thread-safe; :meth:`run` is called from a request's
    worker thread."""

    def __init__(self, *, memory_limit_mb: float = MEMORY_LIMIT_MB,
                 time_limit_s: float = TIME_LIMIT_S, keep: int = OVERALL,
                 preload: tuple[str, ...] = PRELOAD) -> None:
        self.memory_limit_mb, self.time_limit_s = memory_limit_mb, time_limit_s
        self.keep, self.preload = keep, preload
        self._lock = threading.Lock()
        self._idle: list[_Worker] = []
        self._busy: set[_Worker] = set()
        self._closed = False
        #: per finished request: (job name, seconds, peak resident MiB, outcome)
        self.last: tuple[str, float, float, str] | None = None

    def warm(self, count: int = 1) -> None:
        """Start ``count`` workers now (in the background: they import while nobody
        waits)."""
        with self._lock:
            if self._closed:
                return
            for _ in range(max(0, count - len(self._idle))):
                self._idle.append(_Worker(self.preload))

    def _take(self) -> _Worker:
        with self._lock:
            if self._closed:
                raise RuntimeError("the server is shutting down")
            while self._idle:
                w = self._idle.pop()
                if w.process.is_alive():
                    self._busy.add(w)
                    return w
                w.kill()
            w = _Worker(self.preload)
            self._busy.add(w)
            return w

    def _give(self, w: _Worker, healthy: bool) -> None:
        with self._lock:
            self._busy.discard(w)
            keep = healthy and not self._closed and len(self._idle) < self.keep \
                and w.process.is_alive() and resident_mb(w.process.pid or 0) < RECYCLE_MB
            if keep:
                self._idle.append(w)
        if not keep:
            threading.Thread(target=w.kill if not healthy else w.close, daemon=True,
                             name="seamteach-heavy-end").start()
            if not self._closed:  # a fresh one for the next request, imported ahead
                threading.Thread(target=self.warm, daemon=True,
                                 name="seamteach-heavy-warm").start()

    def run(self, job: Callable[..., Any], *args: Any, cancel: Callable[[], bool]) -> Any:
        """``job(*args)`` (picklable, importable) in a worker; its result, or its
        exception raised here. :class:`Cancelled` as soon as ``cancel()`` turns True,
        :class:`TooHeavy` past the memory or time limit (the worker killed either way)."""
        w = self._take()
        t0, peak, outcome = time.monotonic(), 0.0, "error"
        started, running = t0, False
        healthy = False
        try:
            w.conn.send(("job", job, args))
            while True:
                if w.conn.poll(POLL_S):
                    msg = w.conn.recv()
                    if msg[0] == "ready":
                        w.ready = True
                        continue
                    if msg[0] == "started":
                        t0, running = time.monotonic(), True
                        continue
                    break
                if cancel():
                    outcome = "cancelled"
                    raise Cancelled("the client went away")
                if not w.process.is_alive():
                    raise RuntimeError("the heavy-request process ended "
                                       f"({w.process.exitcode})")
                rss = resident_mb(w.process.pid or 0)
                peak = max(peak, rss)
                if rss > self.memory_limit_mb:
                    outcome = "memory"
                    raise TooHeavy(f"this request needs more than the server's "
                                   f"{self.memory_limit_mb:.0f} MiB for heavy work: "
                                   "ask for less (fewer points, a shorter stretch)")
                if running and time.monotonic() - t0 > self.time_limit_s:
                    outcome = "time"
                    raise TooHeavy(f"this request takes longer than the server's "
                                   f"{self.time_limit_s:.0f} s for heavy work: ask for "
                                   "less (fewer points, a shorter stretch)")
            healthy = True
            status, value = msg
            outcome = "ok" if status == "ok" else "error"
        except (EOFError, OSError):
            raise RuntimeError("the heavy-request process ended "
                               f"({w.process.exitcode})") from None
        finally:
            if not healthy:
                w.kill()
            self._give(w, healthy)
            self.last = (getattr(job, "__qualname__", str(job)), time.monotonic() - started,
                         peak, outcome)
        if status == "error":
            raise value
        return value

    @property
    def busy(self) -> list[multiprocessing.process.BaseProcess]:
        """The processes of the workers running a request now."""
        with self._lock:
            return [w.process for w in self._busy]

    @property
    def processes(self) -> list[multiprocessing.process.BaseProcess]:
        """The workers' processes (idle and busy)."""
        with self._lock:
            return [w.process for w in (*self._idle, *self._busy)]

    def close(self) -> None:
        """End every worker (the busy ones killed)."""
        with self._lock:
            self._closed = True
            idle, busy = list(self._idle), list(self._busy)
            self._idle.clear()
        for w in idle:
            w.close()
        for w in busy:
            w.kill()


_shared: Workers | None = None
_shared_lock = threading.Lock()


def shared_workers() -> Workers:
    """The process's workers (every app in this process uses them; ended at exit)."""
    global _shared
    with _shared_lock:
        if _shared is None:
            _shared = Workers()
            atexit.register(_shared.close)
        return _shared
