"""The compiled kernels prepared before the first session: compiled into their cache in a
process of their own, then loaded here.

A fresh install (every CI clone, a new container) has no compiled kernels: compiled on
first use they cost a loaded 2-core machine a minute and more, inside the teaching
worker's first frames, and they hold the GIL the server's event loop needs. Here the
compilation runs in a child process (the server's interpreter stays free), reporting how
many of the :data:`KERNEL_MODULES`' kernels it has compiled; then this process loads them
from the cache (a fraction of a second). numba keeps the cache beside the sources, or
where ``NUMBA_CACHE_DIR`` points (the server sets it in its data folder when the install
is read-only: backend.kernelcache).
"""

from __future__ import annotations

import contextlib
import importlib
import multiprocessing
import threading
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from core.children import end_with_parent

#: every module with compiled (numba) kernels that a teaching session runs
KERNEL_MODULES = ("core.geometry._lens", "core.vision._chain_kernels",
                  "core.vision._curve_kernels", "core.vision._fits",
                  "core.vision._fusion_kernels", "core.vision._profile_kernels",
                  "core.vision._stripe_kernels", "core.vision.columns", "core.teach._pathfit")


def kernel_count() -> int:
    """How many compiled kernels the :data:`KERNEL_MODULES` define (each once, where it
    is defined)."""
    from numba.core.registry import CPUDispatcher

    return len({id(v) for name in KERNEL_MODULES
                for v in vars(importlib.import_module(name)).values()
                if isinstance(v, CPUDispatcher) and v.py_func.__module__ == name})


def warm_all() -> None:
    """Run every kernel a session runs once on synthetic data (the groove, the stripes,
    the fusion: core.vision.warm; the path's fit), so that each is loaded from its cache
    or compiled now."""
    from core.formats.pathfile import RawPoints
    from core.teach.path import process
    from core.vision.warm import warm_kernels

    warm_kernels()
    y = np.linspace(0.0, 20.0, 60)
    p = np.stack([0.05 * np.sin(y), y, np.zeros_like(y)], axis=1)
    n = np.tile([0.0, 0.0, 1.0], (len(y), 1))
    with contextlib.suppress(Exception):  # warming only
        process(RawPoints(p=p, n=n, t=y / 38.0, frame=np.arange(len(y), dtype=np.int64),
                          width=np.full(len(y), 0.05), weight=np.ones(len(y))))


def _compile(conn: Any) -> None:
    end_with_parent()
    try:
        from numba.core import event

        total = kernel_count()
        conn.send(("total", total))
        seen: set[int] = set()

        class Counted(event.Listener):
            def on_start(self, ev: Any) -> None:
                pass

            def on_end(self, ev: Any) -> None:
                dispatcher = ev.data["dispatcher"]
                key = id(dispatcher)
                # (numba's own jitted helpers compile too: only ours are counted)
                if getattr(dispatcher.py_func, "__module__", "") in KERNEL_MODULES \
                        and key not in seen:
                    seen.add(key)
                    conn.send(("done", min(len(seen), total)))

        with event.install_listener("numba:compile", Counted()):
            warm_all()
        conn.send(("finished", len(seen)))
    except Exception as exc:  # reported: the parent compiles them itself
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
    finally:
        conn.close()


State = Literal["waiting", "preparing", "ready", "failed"]


@dataclass(frozen=True)
class KernelProgress:
    """Where the preparation is: ``state`` (waiting: not started; preparing; ready: a
    session starts without compiling; failed: a session compiles what it needs, slowly),
    ``done`` of ``total`` kernels compiled (0 of 0 until the child has counted them),
    ``compiled`` (how many the child had to compile: 0 when the cache had them all) and
    ``reason`` (why it failed; or, ready, why the child could not compile them and this
    process did)."""

    state: State
    done: int = 0
    total: int = 0
    compiled: int = 0
    reason: str = ""

    @property
    def text(self) -> str:
        """For the operator: "preparing the vision kernels 12/73", "" once ready."""
        if self.state == "preparing":
            return (f"preparing the vision kernels {self.done}/{self.total}" if self.total
                    else "preparing the vision kernels")
        if self.state == "failed":
            return f"the vision kernels are compiled on first use ({self.reason})"
        return ""


class KernelPreparation:
    """Prepares the kernels once (:meth:`start`), in the background; thread-safe."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._progress = KernelProgress("waiting")
        self._ready = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def progress(self) -> KernelProgress:
        with self._lock:
            return self._progress

    @property
    def preparing(self) -> bool:
        return self.progress.state == "preparing"

    def wait(self, timeout: float | None = None) -> bool:
        """Wait until the preparation has ended (ready or failed); False on timeout."""
        return self._ready.wait(timeout)

    def _set(self, **changes: Any) -> None:
        from dataclasses import replace

        with self._lock:
            self._progress = replace(self._progress, **changes)

    def start(self) -> KernelPreparation:
        """Start preparing (once; later calls do nothing)."""
        with self._lock:
            if self._thread is not None:
                return self
            self._progress = KernelProgress("preparing")
            self._thread = threading.Thread(target=self._run, name="seamteach-kernels",
                                            daemon=True)
        self._thread.start()
        return self

    def _run(self) -> None:
        compiled, reason = 0, ""
        try:
            ctx = multiprocessing.get_context("spawn")
            mine, theirs = ctx.Pipe(duplex=False)
            child = ctx.Process(target=_compile, args=(theirs,), daemon=True,
                                name="seamteach-kernels")
            child.start()
            theirs.close()
            try:
                while True:
                    try:
                        msg = mine.recv()
                    except EOFError:
                        reason = f"the compiling process ended ({child.exitcode})"
                        break
                    if msg[0] == "total":
                        self._set(total=msg[1])
                    elif msg[0] == "done":
                        self._set(done=msg[1])
                    elif msg[0] == "finished":
                        compiled = msg[1]
                        break
                    else:
                        reason = msg[1]
                        break
            finally:
                child.join(10)
                if child.is_alive():
                    child.kill()
                    child.join(5)
                mine.close()
            warm_all()  # here: loaded from the cache the child filled (or compiled now)
            state: State = "ready"
        except Exception as exc:
            state, reason = "failed", reason or f"{type(exc).__name__}: {exc}"
        p = self.progress
        self._set(state=state, compiled=compiled, done=p.total if state == "ready" else p.done,
                  reason=reason)
        self._ready.set()
