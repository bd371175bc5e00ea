"""Heavy reads in a process of their own, at low priority, bounded per client.

Comparing two 200,000-point paths is seconds of pure-Python parsing that holds the GIL:
run beside a live session in the server's process, two such requests halved the
session's frame rate. A comparison over :data:`OFFLOAD_POINTS` points therefore runs in a
separate process (spawned per request, ``nice`` 19, reading the two paths from the
database itself) that the session's threads never wait on and that the operating system
serves last; it is killed when the client goes away. Each client address may have
:data:`PER_CLIENT` such requests at once, the server :data:`OVERALL`: beyond that, 429
with ``Retry-After``."""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import threading
from collections.abc import Callable, Iterator
from typing import Any

#: comparisons of more points than this (both paths together) run in their own process
OFFLOAD_POINTS = 20_000
#: heavy requests at once: per client address, and in all
PER_CLIENT, OVERALL = 1, 2


class Busy(Exception):
    """Too many heavy requests at once (of this client, or in all)."""


class Cancelled(Exception):
    """The client went away: the work was stopped."""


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


def _child(job: Callable[..., Any], args: tuple, conn: Any) -> None:
    with contextlib.suppress(OSError):
        os.nice(19)  # the live session comes first
    try:
        conn.send(("ok", job(*args)))
    except Exception as exc:  # sent back, raised in the server
        conn.send(("error", exc))
    finally:
        conn.close()


def run_apart(job: Callable[..., Any], *args: Any, cancel: Callable[[], bool],
              poll_s: float = 0.1) -> Any:
    """``job(*args)`` (picklable, importable) in a new low-priority process; its result,
    or its exception raised here. :class:`Cancelled` (the process killed) as soon as
    ``cancel()`` turns True."""
    ctx = multiprocessing.get_context("spawn")
    mine, theirs = ctx.Pipe(duplex=False)
    process = ctx.Process(target=_child, args=(job, args, theirs), daemon=True,
                          name="seamteach-heavy")
    process.start()
    theirs.close()
    try:
        while not mine.poll(poll_s):
            if cancel():
                raise Cancelled("the client went away")
            if not process.is_alive() and not mine.poll(0):
                raise RuntimeError(f"the heavy-request process ended ({process.exitcode})")
        status, value = mine.recv()
    finally:
        if process.is_alive():
            process.kill()
        process.join(5)
        mine.close()
    if status == "error":
        raise value
    return value
