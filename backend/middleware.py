"""The ASGI guards in front of every route: the ``Host`` allowlist (DNS rebinding), the
cross-site guard on mutations, the body limit, and the security headers.

Who may reach the server by which name: the loopback names, the configured host (unless
a wildcard) and ``Settings.allowed_hosts`` (:func:`trusted_hosts`). A request naming
another ``Host`` is refused (400, or a closed websocket) whatever it asks: a page on a
rebound ``evil.example`` reaches nothing. A browser's ``Origin`` is the server's own only
when its host is trusted and host and port are the request's (which passed the
allowlist), or when it is listed in ``Settings.allowed_origins``."""

from __future__ import annotations

from typing import Any, ClassVar
from urllib.parse import urlsplit

from fastapi.responses import JSONResponse

from backend.settings import LOOPBACK, Settings

#: hosts that name every interface: never a name a browser sends
WILDCARDS = ("0.0.0.0", "::", "")


def trusted_hosts(settings: Settings) -> frozenset[str]:
    """The host names requests may carry in ``Host`` (lower case, no port)."""
    names = {*LOOPBACK, *(h.strip().lower().strip("[]") for h in settings.allowed_hosts)}
    if settings.host not in WILDCARDS:
        names.add(settings.host.lower().strip("[]"))
    return frozenset(n.rstrip(".") for n in names if n)


def split_host(value: str) -> tuple[str, int | None] | None:
    """``name[:port]`` or ``[v6][:port]`` → (lower-case name, port); None if malformed."""
    try:
        parts = urlsplit("//" + value)
        name, port = parts.hostname, parts.port
    except ValueError:
        return None
    if not name or parts.path or parts.query or parts.fragment or parts.username:
        return None
    return name.rstrip("."), port


def host_allowed(host: str | None, trusted: frozenset[str]) -> bool:
    """Is the request's ``Host`` header one of ``trusted`` (any port)? ``*`` trusts all."""
    if "*" in trusted:
        return True
    if host is None:
        return False
    parsed = split_host(host)
    return parsed is not None and parsed[0] in trusted


def origin_allowed(origin: str | None, host: str | None, trusted: frozenset[str],
                   allowed_origins: list[str]) -> bool:
    """A browser's ``Origin`` is allowed when listed, or when it is the server's own: an
    http(s) origin whose host is trusted and whose host and port are the request's
    ``Host``. No Origin (not a browser, or a same-origin GET) is allowed."""
    if origin is None:
        return True
    if origin.rstrip("/") in (o.rstrip("/") for o in allowed_origins):
        return True
    scheme, sep, rest = origin.partition("://")
    if not sep or scheme not in ("http", "https") or host is None:
        return False
    own, theirs = split_host(host), split_host(rest)
    if own is None or theirs is None or (theirs[0] not in trusted and "*" not in trusted):
        return False
    default = 443 if scheme == "https" else 80
    return own[0] == theirs[0] and (own[1] or default) == (theirs[1] or default)


def _headers(scope: dict) -> dict[bytes, bytes]:
    return dict(scope.get("headers") or [])


def _text(value: bytes | None) -> str | None:
    return None if value is None else value.decode("latin-1")


class HostGuard:
    """Refuses a request or websocket whose ``Host`` is not trusted (see the module)."""

    def __init__(self, app: Any, trusted: frozenset[str]) -> None:
        self.app, self.trusted = app, trusted

    async def __call__(self, scope: dict, receive: Any, send: Any) -> None:
        if scope["type"] in ("http", "websocket") and not host_allowed(
                _text(_headers(scope).get(b"host")), self.trusted):
            if scope["type"] == "websocket":
                await send({"type": "websocket.close", "code": 1008,
                            "reason": "host not allowed"})
                return
            response = JSONResponse({"detail": "host not allowed (the Host header is not "
                                               "one of this server's names: "
                                               "SEAMTEACH_ALLOWED_HOSTS)"}, status_code=400)
            await response(scope, receive, send)
            return
        await self.app(scope, receive, send)


class CrossSiteGuard:
    """403 for a mutating request (POST, PUT, PATCH, DELETE) that a browser sends from a
    foreign page: its ``Origin`` (or, without one, its ``Referer``) is not allowed, or the
    browser itself says ``Sec-Fetch-Site: cross-site``/``same-site`` (another site, or
    another port of this host). No other web page can stop a session or delete a path
    through the operator's browser."""

    MUTATING: ClassVar[set[str]] = {"POST", "PUT", "PATCH", "DELETE"}

    def __init__(self, app: Any, trusted: frozenset[str], allowed: list[str]) -> None:
        self.app, self.trusted, self.allowed = app, trusted, allowed

    def refused(self, scope: dict) -> bool:
        headers = _headers(scope)
        host = _text(headers.get(b"host"))
        origin = _text(headers.get(b"origin"))
        if origin is not None:
            return not origin_allowed(origin, host, self.trusted, self.allowed)
        referer = _text(headers.get(b"referer"))
        if referer is not None:
            parts = urlsplit(referer)
            if not origin_allowed(f"{parts.scheme}://{parts.netloc}", host, self.trusted,
                                  self.allowed):
                return True
        return _text(headers.get(b"sec-fetch-site")) in ("cross-site", "same-site")

    async def __call__(self, scope: dict, receive: Any, send: Any) -> None:
        if scope["type"] == "http" and scope["method"] in self.MUTATING and \
                self.refused(scope):
            response = JSONResponse({"detail": "cross-site request refused (Origin, "
                                               "Referer or Sec-Fetch-Site not allowed)"},
                                    status_code=403)
            await response(scope, receive, send)
            return
        await self.app(scope, receive, send)


class SecurityHeaders:
    """No page of this server may be framed by another (clickjacking), no content is
    sniffed into another type, no address leaks to other sites in ``Referer``."""

    HEADERS: ClassVar[list[tuple[bytes, bytes]]] = [
        (b"x-frame-options", b"DENY"),
        (b"content-security-policy", b"frame-ancestors 'none'"),
        (b"x-content-type-options", b"nosniff"),
        (b"referrer-policy", b"same-origin"),
    ]

    def __init__(self, app: Any) -> None:
        self.app = app

    async def __call__(self, scope: dict, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return

        async def with_headers(message: dict) -> None:
            if message["type"] == "http.response.start":
                names = {k.lower() for k, _ in message.get("headers", [])}
                message["headers"] = [*message.get("headers", []),
                                      *(h for h in self.HEADERS if h[0] not in names)]
            await send(message)

        await self.app(scope, receive, with_headers)


class BodyLimit:
    """413 for request bodies over ``limit`` bytes: by Content-Length up front, and by
    counting the bytes of bodies sent without one (chunked)."""

    def __init__(self, app: Any, limit: int) -> None:
        self.app, self.limit = app, limit

    async def __call__(self, scope: dict, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        length = _headers(scope).get(b"content-length")
        if length is not None and (not length.isdigit() or int(length) > self.limit):
            await self._refuse(scope, receive, send)
            return
        if length is not None:
            await self.app(scope, receive, send)
            return
        # no Content-Length (chunked): read the body here, up to the limit, then replay it
        body, more = b"", True
        while more:
            message = await receive()
            if message["type"] != "http.request":
                break
            body += message.get("body", b"")
            more = message.get("more_body", False)
            if len(body) > self.limit:
                await self._refuse(scope, receive, send)
                return
        sent = False

        async def replay() -> dict:
            nonlocal sent
            if not sent:
                sent = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)

    async def _refuse(self, scope: dict, receive: Any, send: Any) -> None:
        response = JSONResponse({"detail": f"request body over {self.limit} bytes"},
                                status_code=413)
        await response(scope, receive, send)
