"""A raw viser websocket client for attack tests: it speaks the wire protocol (msgpack
messages up, zstd-framed message windows down) with viser's own message classes, and
knows nothing of seamteach's console: it finds widgets by their label in what the server
sends, as a hand-written attacker's script would."""

from __future__ import annotations

import asyncio
import time
from typing import Any

import msgspec
import websockets
import zstandard
from viser import _messages

PROTOCOL = "viser-v1.1.1"


def encode(message: Any) -> bytes:
    """One client message on the wire (what the browser sends)."""
    return msgspec.msgpack.encode(message.as_serializable_dict())


def decode_window(frame: bytes) -> list[dict[str, Any]]:
    """The messages of one server → client frame (their binary buffers left out)."""
    size = int.from_bytes(frame[:8], "little")
    compressed = int.from_bytes(frame[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(frame[16:16 + compressed],
                                                     max_output_size=size)
    return list(msgspec.msgpack.decode(inner)["messages"])


CAMERA = _messages.ViewerCameraMessage(
    wxyz=(1.0, 0.0, 0.0, 0.0), position=(0.1, 0.1, 0.1), fov=1.0, near=0.001, far=100.0,
    image_height=600, image_width=800, look_at=(0.0, 0.0, 0.0), up_direction=(0.0, 0.0, 1.0))


class RawClient:
    """``async with RawClient(url, origin=…) as c``: connected; ``c.messages`` holds every
    message received so far (``pump`` reads more)."""

    def __init__(self, url: str, *, origin: str | None = None,
                 headers: dict[str, str] | None = None) -> None:
        self.url, self.origin, self.headers = url, origin, headers
        self.messages: list[dict[str, Any]] = []
        self.ws: Any = None
        self.closed = False

    async def __aenter__(self) -> RawClient:
        self.ws = await websockets.connect(self.url, subprotocols=[PROTOCOL],
                                           origin=self.origin, open_timeout=10,
                                           additional_headers=self.headers, max_size=None)
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.ws.close()

    async def send(self, message: Any) -> None:
        """Send (a message class or raw bytes/text); into a closed socket: nothing."""
        try:
            await self.ws.send(message if isinstance(message, bytes | str)
                               else encode(message))
        except websockets.exceptions.ConnectionClosed:
            self.closed = True

    async def pump(self, seconds: float) -> None:
        """Read what the server sends for ``seconds`` (or until it closes)."""
        end = time.monotonic() + seconds
        while not self.closed and time.monotonic() < end:
            try:
                frame = await asyncio.wait_for(self.ws.recv(), max(0.01, end - time.monotonic()))
            except TimeoutError:
                return
            except websockets.exceptions.ConnectionClosed:
                self.closed = True
                return
            if isinstance(frame, bytes) and len(frame) >= 16:
                self.messages.extend(decode_window(frame))

    async def until(self, predicate: Any, timeout: float = 20.0) -> bool:
        """Pump until ``predicate(self)`` holds (True) or ``timeout`` passes (False)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate(self):
                return True
            if self.closed:
                return bool(predicate(self))
            await self.pump(0.1)
        return bool(predicate(self))

    def widget(self, label: str, kind: str | None = None) -> str | None:
        """The uuid of the newest widget labelled ``label`` (of message type ``kind``)."""
        for m in reversed(self.messages):
            props = m.get("props")
            if isinstance(props, dict) and props.get("label") == label and \
                    (kind is None or m.get("type") == kind):
                return str(m["uuid"])
        return None

    def notifications(self) -> list[str]:
        """The titles of the notifications received."""
        return [m["props"]["title"] for m in self.messages
                if m.get("type") == "NotificationShowMessage" and "props" in m]

    async def set_value(self, uuid: str, value: Any) -> None:
        await self.send(_messages.GuiUpdateMessage(uuid=uuid, updates={"value": value}))

    async def login(self, token: str) -> str:
        """Type ``token`` into the login modal and press *Log in*; the notification's
        title the server answers with."""
        assert await self.until(lambda c: c.widget("Log in") is not None), "no login modal"
        before = len(self.notifications())
        await self.set_value(str(self.widget("Token")), token)
        await self.set_value(str(self.widget("Log in")), True)
        await self.until(lambda c: len(c.notifications()) > before, 10.0)
        titles = self.notifications()
        return titles[-1] if len(titles) > before else "(no answer)"
