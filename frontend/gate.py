"""Only the relay reaches the console.

The viser server listens on a loopback port, and any page in any browser on this machine
could open a websocket to it. :class:`RelayGate` sits in front of viser's own connection
handling (the first of its connect callbacks, before any of the client's messages is
handled): a connection must carry the per-process secret that only the REST app's relay
(``backend/console/relay.py``) knows, in :data:`RELAY_HEADER`; any other is closed and none
of its messages reaches a handler. The relay names the browser's address in
:data:`CLIENT_HEADER` (trusted only beside the secret), which the login limits count by.

The gate also removes viser's share tunnel (``ShareUrlRequest`` would publish the console
on the internet through ``share.viser.studio``): its handlers are unregistered, its
messages dropped, the server's ``request_share_url`` refuses, whatever a client sends.
A handler that fails on a client's malformed message is logged as one line per client,
not as a traceback per message.

This relies on viser's infra layer (``viser.infra.WebsockServer``: its connect-callback
list, live connections and incoming-message dispatch); ``tests/backend/
test_console_doors.py`` checks it against the installed viser with raw websocket clients.
"""

from __future__ import annotations

import functools
import logging
import secrets
from typing import Any

import viser
from viser import _messages

log = logging.getLogger("seamteach.console")

#: the relay's secret, on the websocket request to the internal viser server
RELAY_HEADER = "X-Seamteach-Relay"
#: the browser's address as the relay saw it (the login limits count by it)
CLIENT_HEADER = "X-Seamteach-Client"
#: messages never handled, from anyone: the share tunnel
DENIED_MESSAGES: tuple[type, ...] = (_messages.ShareUrlRequest, _messages.ShareUrlDisconnect)


class ShareRefused(PermissionError):
    """The console is never published through a share tunnel."""


class RelayGate:
    """Installs itself on ``server`` (see the module); ``secret`` is what the relay sends
    in :data:`RELAY_HEADER`."""

    def __init__(self, server: viser.ViserServer, secret: str) -> None:
        if len(secret) < 16:
            raise ValueError("the relay secret must be at least 16 characters")
        self.secret = secret
        #: client ids refused (closed without a message handled), while connected
        self.refused: set[int] = set()
        #: client id → the browser's address the relay named
        self.address: dict[int, str] = {}
        #: direct connections refused so far
        self.refusals = 0
        self._failed_once: set[int] = set()
        ws: Any = server._websock_server
        self._ws = ws
        for cls in DENIED_MESSAGES:
            ws._incoming_handlers.pop(cls, None)
        server.request_share_url = _refuse_share  # type: ignore[method-assign]
        server.disconnect_share_url = _no_share  # type: ignore[method-assign]
        dispatch = ws._handle_incoming_message

        async def handle(client_id: int, message: Any) -> None:
            if client_id in self.refused or isinstance(message, DENIED_MESSAGES):
                return
            await self._guarded(dispatch, client_id, message)

        ws._handle_incoming_message = handle
        ws._client_connect_cb.insert(0, self._check)
        ws.on_client_disconnect(self._forget)

    async def _guarded(self, dispatch: Any, client_id: int, message: Any) -> None:
        try:
            await dispatch(client_id, message)
        except Exception as exc:  # a client's malformed message: one line per client
            if client_id not in self._failed_once:
                self._failed_once.add(client_id)
                log.warning("console: client %s sent a message its handler refused "
                            "(%s: %s); further ones are dropped silently", client_id,
                            type(message).__name__, exc)

    async def _check(self, conn: Any) -> None:
        connection = self._ws._live_connections.get(conn.client_id)
        headers = connection.request.headers if connection is not None else {}
        given = headers.get(RELAY_HEADER, "") or ""
        if secrets.compare_digest(given.encode("utf-8", "replace"),
                                  self.secret.encode("utf-8")):
            self.address[conn.client_id] = headers.get(CLIENT_HEADER) or "relay"
            # (the share messages have server-level handlers only: dropped there)
            conn._handle_incoming_message = functools.partial(
                self._guarded, conn._handle_incoming_message)
            return
        self.refused.add(conn.client_id)
        self.refusals += 1

        async def drop(_client_id: int, _message: Any) -> None:
            return None

        conn._handle_incoming_message = drop
        peer = getattr(connection, "remote_address", None)
        log.warning("console: refused a direct connection from %s (only the relay at "
                    "/console/ may connect)", peer[0] if peer else "?")
        if connection is not None:
            await connection.close(1008, "connect through /console/")

    async def _forget(self, conn: Any) -> None:
        self.refused.discard(conn.client_id)
        self.address.pop(conn.client_id, None)
        self._failed_once.discard(conn.client_id)


def _refuse_share(*_args: Any, **_kwargs: Any) -> str | None:
    raise ShareRefused("seamteach never publishes its console through a share tunnel")


def _no_share() -> None:
    return None
