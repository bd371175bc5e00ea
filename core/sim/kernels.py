"""The compiled kernels prepared before the first session: compiled into their cache in a
process of their own by a short session on the twin (every kernel a session runs, with
the argument types it runs them with), then loaded here.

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
import os
import pickle
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from core.children import end_with_parent

#: every module with compiled (numba) kernels that a teaching session runs
KERNEL_MODULES = ("core.geometry._lens", "core.vision._chain_kernels",
                  "core.vision._curve_kernels", "core.vision._fits",
                  "core.vision._fusion_kernels", "core.vision._profile_kernels",
                  "core.vision._stripe_kernels", "core.vision.columns", "core.teach._pathfit")


def kernel_count() -> int:
    """How many compiled kernels the :data:`KERNEL_MODULES` define (each once, where it
    is defined)."""
    return len({id(v) for v in _ours().values()})


#: the warm-up session: this many frames of the flat twin (then its path is processed)
WARM_FRAMES = 48


def warm_all() -> None:
    """Run every kernel a session runs: the groove, the stripes and the fusion on a
    synthetic scene (core.vision.warm), then a short session on the flat twin (its
    tracking, its fusion window, its path), so that each is loaded from its cache or
    compiled now."""
    from core.sim.source import SimulatedSource
    from core.sim.workpieces import make_workpiece
    from core.teach.session import TeachingSession
    from core.vision.warm import warm_kernels

    warm_kernels()
    with contextlib.suppress(Exception):  # warming only
        session = TeachingSession(SimulatedSource(make_workpiece("flat"), seed=1))
        session.start()
        while session.alive and session.snapshot().frames < WARM_FRAMES:
            session.join(0.02)
        session.stop(120.0)


def _ours() -> dict[tuple[str, str], Any]:
    """The kernels of :data:`KERNEL_MODULES` by (module, name), each where it is
    defined."""
    from numba.core.registry import CPUDispatcher

    return {(name, k): v for name in KERNEL_MODULES
            for k, v in vars(importlib.import_module(name)).items()
            if isinstance(v, CPUDispatcher) and v.py_func.__module__ == name}


Signatures = list[tuple[str, str, list[Any]]]


def _signatures_file() -> Path:
    """Where the kernels' signatures are kept beside their cache (what a later start loads
    without the child): ``NUMBA_CACHE_DIR`` when set, else this package's cache folder."""
    from numba.core import config

    cache_dir = getattr(config, "CACHE_DIR", "")
    folder = Path(cache_dir) if cache_dir else Path(__file__).parent / \
        "__pycache__"
    return folder / "seamteach-kernels.signatures"


def _saved_signatures() -> Signatures | None:
    """The signatures a previous preparation saved, if every one of them is in the cache
    now (loaded from it without compiling anything); else None."""
    try:
        signatures = pickle.loads(_signatures_file().read_bytes())
        kernels = _ours()
        for module, name, sigs in signatures:
            dispatcher = kernels[(module, name)]
            for sig in sigs:
                if dispatcher._cache.load_overload(sig, dispatcher.targetctx) is None:
                    return None
        return signatures
    except Exception:  # (none saved, another version's, a cache cleared: prepare anew)
        return None


def _save_signatures(signatures: Signatures) -> None:
    with contextlib.suppress(OSError):
        path = _signatures_file()
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        tmp.write_bytes(pickle.dumps(signatures))
        os.replace(tmp, path)


def load(signatures: Signatures) -> int:
    """Load the kernels compiled elsewhere from their cache, by their ``signatures``
    ((module, name, numba signatures) as :func:`_compile` reports them), without running
    anything; how many signatures were loaded."""
    kernels, n = _ours(), 0
    for module, name, sigs in signatures:
        dispatcher = kernels.get((module, name))
        if dispatcher is None:
            continue
        for sig in sigs:
            dispatcher.compile(sig)
            n += 1
    return n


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
        conn.send(("finished", len(seen), [(m, k, list(d.signatures))
                                           for (m, k), d in _ours().items() if d.signatures]))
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
        signatures: Signatures | None = None
        saved = _saved_signatures()
        if saved is not None:  # all cached: loaded here at once, no child, nothing run
            try:
                load(saved)
                self._set(state="ready", done=kernel_count(), total=kernel_count())
                self._ready.set()
                return
            except Exception as exc:
                reason = f"{type(exc).__name__}: {exc}"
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
                        compiled, signatures = msg[1], msg[2]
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
            if signatures is not None:
                try:  # here: loaded from the cache the child filled, nothing run
                    load(signatures)
                    _save_signatures(signatures)
                except Exception as exc:
                    reason, signatures = f"{type(exc).__name__}: {exc}", None
            if signatures is None:
                warm_all()  # (the child could not: compiled here)
            state: State = "ready"
        except Exception as exc:
            state, reason = "failed", reason or f"{type(exc).__name__}: {exc}"
        p = self.progress
        self._set(state=state, compiled=compiled, done=p.total if state == "ready" else p.done,
                  reason=reason)
        self._ready.set()
