"""The operator console served through the REST app, on one port: ``/console/`` serves the
viser client's page, and its websocket is relayed to the viser server, which listens on
the loopback only and lets in nothing but this relay (the per-process secret of
:mod:`frontend.gate`, sent in its header). The relay refuses a websocket whose ``Origin``
is foreign (see :mod:`backend.middleware`), so that no other web page open in the
operator's browser can drive the console; it forwards only well-formed viser messages
and never the share tunnel's; with a token configured, each browser also logs in (the
console's login modal) before any control acts."""

from __future__ import annotations

import asyncio
import contextlib
import logging
from pathlib import Path
from typing import Any

import websockets
from fastapi import APIRouter, HTTPException, Request, WebSocket
from fastapi.responses import FileResponse, RedirectResponse, Response
from starlette.websockets import WebSocketDisconnect
from viser._messages import Message as ViserMessage
from viser._messages import ShareUrlDisconnect, ShareUrlRequest
from websockets.typing import Subprotocol

from backend.middleware import origin_allowed, trusted_hosts

router = APIRouter(include_in_schema=False)
log = logging.getLogger("seamteach.console")
#: messages never forwarded (the share tunnel would publish the console)
DROPPED = (ShareUrlRequest, ShareUrlDisconnect)
#: the largest message a browser sends (camera, GUI updates, file uploads of the GUI)
MAX_MESSAGE = 8 * 1024 * 1024


def forwardable(data: bytes | None) -> bool:
    """Is ``data`` a viser client message the console may handle: one viser can decode
    (``viser._messages.Message``: a malformed one would end the connection with a
    traceback), of a type not in :data:`DROPPED`?"""
    if data is None:
        return False
    try:
        message = ViserMessage.deserialize(data)
    except Exception:  # whatever viser's decoder refuses
        return False
    return not isinstance(message, DROPPED)


@router.get("/")
def root() -> Response:
    return RedirectResponse("/console/")


@router.get("/console")
def console_redirect() -> Response:
    return RedirectResponse("/console/")


@router.get("/console/{path:path}")
def console_file(path: str, request: Request) -> Response:
    """The viser client (its page and files), from the installed viser package."""
    console = getattr(request.app.state, "console", None)
    if console is None:
        raise HTTPException(404, "the console is not enabled (SEAMTEACH_VISER_ENABLED)")
    root: Path = console.client_root
    parts = [p for p in path.split("/") if p and p != "."]
    if any(p == ".." for p in parts):
        raise HTTPException(404, "not found")
    target = root.joinpath(*parts) if parts else root / "index.html"
    if not target.is_file():
        raise HTTPException(404, "not found")
    return FileResponse(target, headers={"Cache-Control": "no-cache"})


@router.websocket("/console")
@router.websocket("/console/{path:path}")
async def console_socket(websocket: WebSocket, path: str = "") -> None:
    """Relay the browser's websocket to the viser server (loopback) and back."""
    app = websocket.app
    console = getattr(app.state, "console", None)
    settings = app.state.settings
    if console is None or not origin_allowed(websocket.headers.get("origin"),
                                             websocket.headers.get("host"),
                                             trusted_hosts(settings),
                                             settings.allowed_origins):
        await websocket.close(code=1008, reason="origin not allowed")
        return
    offered = [p.strip() for p in websocket.headers.get("sec-websocket-protocol", "")
               .split(",") if p.strip()]
    protocol = next((p for p in offered if p.startswith("viser-v")), None)
    address = websocket.client.host if websocket.client else "unknown"
    try:
        upstream = await websockets.connect(
            f"ws://127.0.0.1:{console.port}/",
            subprotocols=[Subprotocol(protocol)] if protocol else None,
            additional_headers=console.relay_headers(address),
            max_size=50 * 1024 * 1024, compression=None, open_timeout=10)
    except (OSError, websockets.WebSocketException, TimeoutError):
        await websocket.close(code=1011, reason="console unavailable")
        return
    await websocket.accept(subprotocol=protocol)

    async def to_viser() -> None:
        dropped = 0
        while True:
            message = await websocket.receive()
            if message["type"] == "websocket.disconnect":
                return
            data: Any = message.get("bytes")
            if data is not None and len(data) <= MAX_MESSAGE and forwardable(data):
                await upstream.send(data)
                continue
            dropped += 1
            if dropped == 1:  # one line per connection, not one per message
                log.warning("console relay: dropped a message from %s that is not a "
                            "console message (further ones silently)", address)

    async def to_browser() -> None:
        async for data in upstream:
            if isinstance(data, bytes):
                await websocket.send_bytes(data)
            else:
                await websocket.send_text(data)

    tasks = [asyncio.create_task(to_viser()), asyncio.create_task(to_browser())]
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for t in tasks:
            t.cancel()
        for t in tasks:
            with contextlib.suppress(asyncio.CancelledError, WebSocketDisconnect,
                                     websockets.WebSocketException, RuntimeError, OSError):
                await t
        await upstream.close()
        with contextlib.suppress(RuntimeError, OSError, WebSocketDisconnect):
            await websocket.close()
