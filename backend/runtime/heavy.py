"""Heavy request work without long pauses of the event loop.

Large documents make CPython's cyclic garbage collector scan a million objects at a time
while it holds the GIL (measured: a 6.5 MB path parsed with ``json.loads`` held it for
470 ms, 100 ms of it parsing). :func:`quiet_gc` keeps the collector off while one heavy
request builds and drops its document (freed by reference counting: a parsed JSON
document has no cycles), and :func:`loads` parses with pydantic-core's parser (Rust, 4×
faster than ``json``), falling back to ``json`` for what it refuses (lone surrogates,
which the models then name)."""

from __future__ import annotations

import contextlib
import gc
import json
import threading
from collections.abc import Iterator
from typing import Any

import pydantic_core

_lock = threading.Lock()
_quiet = 0


@contextlib.contextmanager
def quiet_gc() -> Iterator[None]:
    """No cyclic collection while the block runs (nested and threaded uses count)."""
    global _quiet
    with _lock:
        _quiet += 1
        gc.disable()
    try:
        yield
    finally:
        with _lock:
            _quiet -= 1
            if _quiet == 0:
                gc.enable()


def loads(raw: bytes | str) -> Any:
    """Parse JSON (ValueError on bad JSON, RecursionError on absurd nesting)."""
    with quiet_gc():
        try:
            return pydantic_core.from_json(raw)
        except ValueError:
            return json.loads(raw)
