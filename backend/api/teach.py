"""Teaching control: start, stop, status, the path so far, server-sent events."""

from __future__ import annotations

import asyncio
from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, HTTPException, Query, Request
from fastapi.responses import StreamingResponse

from backend.deps import Auth, ServiceDep
from backend.errors import Busy, Conflict, NotFound, NotReady, OutsideDataFolder, Unavailable
from backend.runtime.datafolder import relative_message
from backend.schemas import KernelStatus, Prepared, StartTeaching, Status
from backend.services.teaching.service import TeachingService
from core.errors import FormatError
from core.formats.jsonvalues import strict_dumps
from core.formats.pathfile import document_text

router = APIRouter(prefix="/api", tags=["teaching"])


def status_of(service: TeachingService) -> Status:
    k = service.kernels.progress
    return Status.of(service.generation, service.snapshot()).model_copy(update={
        "kernels": KernelStatus(state=k.state, done=k.done, total=k.total, text=k.text)})


@router.get("/status", response_model=Status)
async def status(service: ServiceDep) -> Status:
    """Engine state, source, frame rate, per-stage timings and the last error."""
    return status_of(service)


@router.post("/teach/start", response_model=Status, status_code=202, dependencies=[Auth],
             responses={409: {"description": "a session is already running, or the "
                                              "source cannot be opened here"},
                        503: {"description": "the vision kernels are still being prepared "
                                             "(first run): try again (Retry-After)"}})
def start(body: StartTeaching, service: ServiceDep) -> Status:
    """Start a teaching session on the simulated sensor or a recording."""
    try:
        service.start(body)
    except Busy as exc:
        raise HTTPException(409, str(exc)) from None
    except NotReady as exc:
        raise HTTPException(503, str(exc), headers={"Retry-After": "5"}) from None
    except OutsideDataFolder as exc:
        raise HTTPException(400, f"source.path: {exc}") from None
    except NotFound as exc:
        raise HTTPException(404, f"source.path: {exc}") from None
    except FormatError as exc:
        raise HTTPException(422, f"source.path: {relative_message(str(exc), service.data_dir)}"
                            ) from None
    except (Unavailable, Conflict) as exc:  # (no such camera; the stage's link refused)
        raise HTTPException(409, f"source: {exc}") from None
    return status_of(service)


@router.post("/teach/prepare", response_model=Prepared, status_code=202, dependencies=[Auth])
def prepare(body: StartTeaching, service: ServiceDep) -> Prepared:
    """Set up a start without starting: the body of the next ``POST /api/teach/start``.
    A simulated twin is built ahead in the background (seconds), so that the start with
    the same body answers at once; nothing is started or reserved."""
    return Prepared(prepared=service.prepare(body))


@router.post("/teach/stop", response_model=Status, dependencies=[Auth])
def stop(service: ServiceDep) -> Status:
    """Stop the running session (the path so far is kept)."""
    try:
        service.stop()
    except NotFound as exc:
        raise HTTPException(404, str(exc)) from None
    return status_of(service)


@router.get("/teach/current", response_class=StreamingResponse,
            responses={200: {"content": {"application/json": {}},
                             "description": "a seamteach-path/1 document"}})
def current(service: ServiceDep) -> StreamingResponse:
    """The current session's path so far, as a seamteach-path/1 document (streamed: its
    detections are read from the session's log one at a time)."""
    try:
        doc, detections = service.current_streamed()
    except NotFound as exc:
        raise HTTPException(404, str(exc)) from None
    pieces = (piece.encode("utf-8") for piece in document_text(doc, detections))
    return StreamingResponse(pieces, media_type="application/json")


@router.get("/teach/events", response_class=StreamingResponse,
            responses={200: {"content": {"text/event-stream": {}}}})
async def events(request: Request, service: ServiceDep,
                 interval_s: Annotated[float, Query(
                     gt=0, le=3600, allow_inf_nan=False,
                     description="seconds between state events (0.05 to 5 in effect)")] = 0.2
                 ) -> StreamingResponse:
    """Server-sent events: ``state`` on every change of state or frame count (at most
    every ``interval_s``), ``points`` with the new fused points (workpiece frame, mm)."""
    interval = min(max(interval_s, 0.05), 5.0)
    steps = max(1, round(interval / 0.05))  # the wait in steps: a stop ends it at once

    async def stream():
        last_status: dict[str, Any] | None = None
        sent_chunks, generation = 0, -1
        yield "retry: 2000\n\n"
        stopping = request.app.state.stopping
        while not stopping.is_set() and not await request.is_disconnected():
            st = service.snapshot()
            if service.generation != generation:
                generation, sent_chunks = service.generation, 0
            s = status_of(service).model_dump()
            if s != last_status:
                last_status = s
                yield f"event: state\ndata: {strict_dumps(s)}\n\n"
            if st is not None and len(st.raw) > sent_chunks:
                new = st.raw[sent_chunks:]
                sent_chunks = len(st.raw)
                pts = np.vstack([c.p for c in new]).round(4).tolist()
                yield f"event: points\ndata: {strict_dumps({'session': generation, 'p': pts})}\n\n"
            for _ in range(steps):
                if stopping.is_set():
                    return
                await asyncio.sleep(interval / steps)

    return StreamingResponse(stream(), media_type="text/event-stream",
                             headers={"Cache-Control": "no-cache"})
