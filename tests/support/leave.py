"""A client that leaves while the server works: a raw HTTP request on its own socket,
closed the moment the server is seen working on it (an event, not a timeout: the same on a
fast machine and a slow one)."""

from __future__ import annotations

import json
import socket
import time
from collections.abc import Callable
from urllib.parse import urlencode, urlsplit


def leave_while_busy(url: str, method: str, path: str, busy: Callable[[], bool], *,
                     params: dict | None = None, body: dict | None = None,
                     timeout_s: float = 60.0) -> bool:
    """Send ``method path`` to the server at ``url``, wait until ``busy()`` turns True,
    then close the connection. True when it left while busy (no answer had come)."""
    u = urlsplit(url)
    target = path + ("?" + urlencode(params) if params else "")
    data = b"" if body is None else json.dumps(body).encode()
    head = (f"{method} {target} HTTP/1.1\r\nHost: {u.hostname}:{u.port}\r\n"
            f"Content-Length: {len(data)}\r\nContent-Type: application/json\r\n"
            "Connection: close\r\n\r\n").encode()
    sock = socket.create_connection((u.hostname, u.port), timeout=timeout_s)
    try:
        sock.sendall(head + data)
        sock.setblocking(False)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if busy():
                return True
            try:
                if sock.recv(1, socket.MSG_PEEK):
                    return False  # answered before it was seen working
            except BlockingIOError:
                pass
            time.sleep(0.005)
        return False
    finally:
        sock.close()
