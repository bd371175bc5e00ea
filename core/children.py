"""Child processes that never outlive the process that started them.

A child started with ``multiprocessing`` (spawn) ends when its pipe closes only if it is
reading it; one busy building a twin or compiling the vision kernels goes on for minutes
after its parent is gone (killed, or ended by a signal that skips ``atexit``). Two
measures, one on each side:

- :func:`end_with_parent`, called first in the child: a daemon thread waits on the
  parent's sentinel and ends the child (``os._exit``) the moment the parent is gone,
  whatever the main thread is doing (pure-Python work releases the GIL every few ms).
  (Not ``PR_SET_PDEATHSIG``: that fires when the *thread* that started the child ends,
  and spares are started from short-lived threads.)
- :func:`end_children`, called by the parent as it shuts down: every child still alive is
  terminated, then killed, and reaped.
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.connection
import os
import threading

#: the exit status of a child ended because its parent was gone
ORPHANED_EXIT = 3


def end_with_parent() -> bool:
    """In a child process: end it (``os._exit(ORPHANED_EXIT)``) as soon as its parent ends.
    False (nothing done) when called in a process with no ``multiprocessing`` parent."""
    parent = multiprocessing.parent_process()
    if parent is None or parent.sentinel is None:
        return False
    sentinel = parent.sentinel

    def watch() -> None:
        multiprocessing.connection.wait([sentinel])
        os._exit(ORPHANED_EXIT)

    threading.Thread(target=watch, name="seamteach-parent-watch", daemon=True).start()
    return True


def end_children(prefix: str = "", *, timeout_s: float = 2.0) -> int:
    """Terminate every ``multiprocessing`` child of this process still alive whose name
    starts with ``prefix`` (SIGTERM, then SIGKILL after ``timeout_s``) and reap them; how
    many there were."""
    children = [c for c in multiprocessing.active_children() if c.name.startswith(prefix)]
    for child in children:
        child.terminate()
    for child in children:
        child.join(timeout_s)
        if child.is_alive():
            child.kill()
            child.join(timeout_s)
    return len(children)
