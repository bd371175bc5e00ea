"""DNS rebinding and other pages: requests must name one of the server's hosts (loopback
by default, plus SEAMTEACH_ALLOWED_HOSTS), an Origin must be the server's own on such a
host, a mutation without Origin but with a foreign Referer or Sec-Fetch-Site is refused,
no page can be framed, and the API pages load nothing from the internet. Against a real
uvicorn server with raw HTTP and websocket clients (the attacker sets Host itself)."""

from __future__ import annotations

import asyncio
import re
import socket as socket_module

import httpx
import pytest
import websockets

from backend.middleware import host_allowed, origin_allowed, trusted_hosts
from backend.settings import Settings
from tests.backend.conftest import LiveServer, make_settings

_names = iter(range(10**6))


def doc() -> dict:
    """A path to save, under a new name each time."""
    return {"name": f"p{next(_names)}", "replace": False, "document": {
        "format": "seamteach-path/1",
        "points": [{"p": [0.0, float(y), 0.0], "n": [0.0, 0.0, 1.0]} for y in range(3)]}}


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    settings = make_settings(tmp_path_factory.mktemp("hosts"), viser_enabled=True,
                             allowed_hosts=["cell7.plant.example"])
    with LiveServer(settings) as srv:
        yield srv


def test_a_rebound_host_reaches_nothing(server):
    port = server.port
    evil = {"Host": f"evil.example:{port}", "Origin": f"http://evil.example:{port}"}
    with httpx.Client(base_url=server.url, timeout=30) as api:
        assert api.post("/api/paths", json=doc(), headers=evil).status_code == 400
        assert api.get("/api/paths", headers={"Host": f"evil.example:{port}"}
                       ).status_code == 400  # reads too: the page would read them
        saved = api.get("/api/paths").json()["total"]
        assert api.post("/api/paths", json=doc(), headers=evil).status_code == 400
        assert api.get("/api/paths").json()["total"] == saved  # nothing was saved
        own = {"Host": f"localhost:{port}", "Origin": f"http://localhost:{port}"}
        assert api.post("/api/paths", json=doc(), headers=own).status_code == 201
        listed = {"Host": f"cell7.plant.example:{port}",
                  "Origin": f"http://cell7.plant.example:{port}"}
        assert api.post("/api/paths", json=doc(), headers=listed).status_code == 201

    async def socket(headers: dict[str, str]) -> None:
        # the URI names the attacker's host (sent as Host), the socket goes to the server
        sock = socket_module.create_connection(("127.0.0.1", port))
        async with websockets.connect(f"ws://{headers['Host']}/console/", sock=sock,
                                      subprotocols=["viser-v1.1.1"], open_timeout=10,
                                      origin=headers["Origin"]) as ws:
            await asyncio.wait_for(ws.recv(), 10)

    with pytest.raises(websockets.exceptions.WebSocketException):
        asyncio.run(socket(evil))
    asyncio.run(socket(listed))


def test_mutations_from_other_pages_without_origin_are_refused(server):
    with httpx.Client(base_url=server.url, timeout=30) as api:
        for headers in ({"Referer": "http://evil.example/page"},
                        {"Referer": f"http://127.0.0.1:{server.port + 1}/x"},
                        {"Sec-Fetch-Site": "cross-site"},
                        {"Sec-Fetch-Site": "same-site"}):  # another port of this host
            assert api.post("/api/paths", json=doc(), headers=headers).status_code == 403, \
                headers
        assert api.post("/api/paths", json=doc(), headers={
            "Referer": f"{server.url}/console/", "Sec-Fetch-Site": "same-origin"}
        ).status_code == 201
        assert api.post("/api/paths", json=doc()).status_code == 201  # not a browser


def test_no_page_can_be_framed_and_docs_load_nothing_from_elsewhere(server):
    with httpx.Client(base_url=server.url, timeout=30) as api:
        for url in ("/console/", "/docs", "/redoc", "/api/status"):
            r = api.get(url)
            assert r.status_code == 200, url
            assert r.headers["x-frame-options"] == "DENY"
            assert "frame-ancestors 'none'" in r.headers["content-security-policy"]
        for page in ("/docs", "/redoc"):
            html = api.get(page).text
            sources = re.findall(r"""(?:src|href)=["']([^"']+)["']""", html) + \
                re.findall(r"""(?:url|Url)\s*:\s*['"]([^'"]+)['"]""", html)
            assert sources, page
            for src in sources:
                assert src.startswith("/"), (page, src)  # served by this server
                assert api.get(src).status_code == 200, src


def test_the_allowlist_and_origin_rules():
    s = Settings(data_dir="d", allowed_hosts="cell7.example, 10.0.0.7")  # the env's form
    trusted = trusted_hosts(s)
    assert {"127.0.0.1", "localhost", "::1", "cell7.example", "10.0.0.7"} <= trusted
    assert host_allowed("[::1]:8000", trusted) and host_allowed("LOCALHOST.", trusted)
    assert not host_allowed("evil.example:8000", trusted)
    assert not host_allowed("localhost@evil.example", trusted)
    assert not host_allowed(None, trusted)
    assert origin_allowed("http://localhost:8000", "localhost:8000", trusted, [])
    assert not origin_allowed("http://localhost:3000", "localhost:8000", trusted, [])
    assert not origin_allowed("http://evil.example:8000", "evil.example:8000", trusted, [])
    assert not origin_allowed("null", "localhost:8000", trusted, [])
    assert origin_allowed("https://hmi.example", "localhost:8000", trusted,
                          ["https://hmi.example"])
    wildcard = trusted_hosts(Settings(data_dir="d", host="0.0.0.0", api_token="t"))
    assert "0.0.0.0" not in wildcard
