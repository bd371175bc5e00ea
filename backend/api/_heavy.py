"""The one way a route runs heavy work (program check, export, preview, inspection, SPC,
report, comparison): admitted (per client and in all: 429 beyond), in a heavy-work
process (backend.runtime.offload) with a session on the server's database, stopped within
:data:`backend.runtime.offload.POLL_S` + the disconnect poll of its client leaving (499), killed
past the memory and time limits (503)."""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Callable
from typing import Any, TypeVar

from fastapi import HTTPException, Request
from fastapi.concurrency import run_in_threadpool

from backend.api._http import http_errors
from backend.db.engine import in_session
from backend.runtime.offload import Busy, Cancelled, HeavyLimits, TooHeavy, Workers

T = TypeVar("T")

#: how often a heavy request asks whether its client is still there (s)
DISCONNECT_POLL_S = 0.2
#: the documented answers of a heavy route
HEAVY_RESPONSES: dict[int | str, dict[str, Any]] = {
    429: {"description": "too many heavy requests at once (this client's, or in all)"},
    499: {"description": "the client went away: the work was stopped"},
    503: {"description": "past the server's memory or time limit for heavy work"}}


def client_of(request: Request) -> str:
    return request.client.host if request.client else "unknown"


async def until_disconnected(request: Request, work: Callable[[Callable[[], bool]], T]
                             ) -> T:
    """Run ``work(cancel)`` in a worker thread; ``cancel()`` turns True when the client
    disconnects (the work stops and nothing is recorded)."""
    gone = threading.Event()

    async def watch() -> None:
        while not gone.is_set():
            if await request.is_disconnected():
                gone.set()
                return
            await asyncio.sleep(DISCONNECT_POLL_S)

    watcher = asyncio.create_task(watch())
    try:
        return await run_in_threadpool(work, gone.is_set)
    finally:
        gone.set()
        watcher.cancel()


async def heavy(request: Request, job: Callable[..., T], *args: Any) -> T:
    """``job(db, *args)`` — importable, its arguments and result picklable — as a heavy
    request: see the module. The library's refusals come back as their HTTP errors."""
    limits: HeavyLimits = request.app.state.heavy
    workers: Workers = request.app.state.workers
    url: str = request.app.state.settings.database

    def run(cancel: Callable[[], bool]) -> T:
        with http_errors():
            result: T = workers.run(in_session, url, job, *args, cancel=cancel)
            return result
    try:
        with limits.admit(client_of(request)):
            return await until_disconnected(request, run)
    except Busy as exc:
        raise HTTPException(429, str(exc), headers={"Retry-After": "2"}) from None
    except Cancelled:
        raise HTTPException(499, "the client went away: the work was stopped") from None
    except TooHeavy as exc:
        raise HTTPException(503, str(exc)) from None
