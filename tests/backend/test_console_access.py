"""Who may drive the console: browsers from the server's own page only (the relay checks
the websocket's Origin), with a token each browser logs in before any control acts, a
disabled control is refused on the server, REST refuses cross-site mutations, and a
server reachable from other machines needs a token."""

from __future__ import annotations

import asyncio
import time

import pytest
import websockets
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.settings import Settings
from frontend.console import Console
from tests.backend.conftest import LiveServer, free_port, make_settings
from tests.frontend.conftest import FakeClient, FakeEvent, open_test_panel


async def _first_message(url: str, origin: str | None) -> bytes:
    async with websockets.connect(url, subprotocols=["viser-v1.1.1"], origin=origin,
                                  open_timeout=10) as ws:
        return await asyncio.wait_for(ws.recv(), 10)


def test_the_relay_refuses_foreign_origins(tmp_path):
    with LiveServer(make_settings(tmp_path, viser_enabled=True,
                                  allowed_origins=["https://cell7.example"])) as srv:
        ws_url = srv.url.replace("http://", "ws://") + "/console"
        assert asyncio.run(_first_message(ws_url, srv.url))  # the page's own origin
        assert asyncio.run(_first_message(ws_url, "https://cell7.example"))  # allowed
        for foreign in ("http://evil.example", f"http://127.0.0.1:{free_port()}"):
            with pytest.raises(websockets.exceptions.WebSocketException):
                asyncio.run(_first_message(ws_url, foreign))


def test_rest_refuses_cross_site_mutations(client):
    evil = {"Origin": "http://evil.example"}
    assert client.post("/api/teach/stop", headers=evil).status_code == 403
    assert client.put("/api/cell", json={}, headers=evil).status_code == 403
    assert client.get("/api/status", headers=evil).status_code == 200  # reads stay public
    own = {"Origin": "http://testserver"}
    assert client.post("/api/teach/stop", headers=own).status_code == 404  # no session
    assert client.post("/api/teach/stop").status_code == 404  # not a browser


@pytest.fixture
def console_with_token(tmp_path):
    settings = make_settings(tmp_path, viser_enabled=True, api_token="s3cret \u2603")
    with TestClient(create_app(settings)) as c:
        yield c, c.app.state.console


def test_with_a_token_no_control_acts_before_the_browser_logs_in(console_with_token):
    client, console = console_with_token
    panel, _ = open_test_panel(console)
    browser = FakeClient(client_id=7)
    doc = {"format": "seamteach-path/1", "points": [
        {"p": [0.0, float(y), 0.0], "n": [0.0, 0.0, 1.0]} for y in range(5)]}
    headers = {"Authorization": "Bearer s3cret \u2603".encode()}
    pid = client.post("/api/paths", json={"name": "kept", "document": doc},
                      headers=headers).json()["id"]
    console.paths_every = 1
    console.refresh()
    assert not panel.run(panel.paths.on_delete, FakeEvent(client=browser))
    assert "log in" in browser.errors[-1]
    assert client.get(f"/api/paths/{pid}").status_code == 200  # not deleted
    assert not panel.run(panel.teach.on_start, FakeEvent(client=browser))
    assert client.get("/api/status").json()["state"] == "idle"
    assert not console.login(7, "wrong")
    assert console.login(7, "s3cret \u2603")
    assert panel.run(panel.paths.on_delete, FakeEvent(client=browser))  # asks first
    other = FakeClient(client_id=8)  # per browser: another one is still out
    assert not panel.answer("Delete", FakeEvent(client=other))  # its answer is refused
    assert client.get(f"/api/paths/{pid}").status_code == 200
    assert panel.run(panel.paths.on_delete, FakeEvent(client=browser))
    assert panel.answer("Delete", FakeEvent(client=browser))
    assert client.get(f"/api/paths/{pid}").status_code == 404
    assert not panel.run(panel.teach.on_start, FakeEvent(client=other))
    for _ in range(5):
        console.login(9, "guess")
    assert not console.login(9, "s3cret \u2603")  # locked out after 5 wrong tries


def test_a_disabled_control_is_refused_on_the_server(tmp_path):
    settings = make_settings(tmp_path, viser_enabled=True)
    with TestClient(create_app(settings)) as client:
        console = client.app.state.console
        panel, _ = open_test_panel(console)
        console.refresh()
        assert panel.teach.stop.disabled  # nothing runs
        stopped = []
        original = panel.actions.stop
        panel.actions.stop = lambda: stopped.append(1) or original()
        browser = FakeClient()
        stop = panel.teach.stop
        assert not panel.run(panel.teach.on_stop, FakeEvent(client=browser, target=stop))
        assert stopped == [] and "disabled" in browser.errors[-1]


def test_beyond_the_loopback_a_token_is_required(tmp_path):
    with pytest.raises(ValueError, match="SEAMTEACH_API_TOKEN"):
        Settings(host="0.0.0.0", data_dir=tmp_path)
    assert Settings(host="0.0.0.0", data_dir=tmp_path, api_token="t").api_token == "t"


def test_a_taken_console_port_fails_instead_of_moving(tmp_path):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(OSError, match=f"port {port}"):
            Console(None, port=port, start=False)  # type: ignore[arg-type]


def _attack(console, port: int, path: str = "/") -> str:
    """A raw websocket client presses the buttons of its own panel the way the browser
    does (the attack of the issue: GuiUpdateMessages for Delete, then for the modal's
    Delete), at ``port`` (the relay's, or viser's own); how far it got: "no panel",
    "panel" (the click asked nothing) or "confirmed" (the modal's Delete pressed)."""
    import msgspec
    from viser import _messages

    # the browser reports its camera first (then viser counts it as connected and builds
    # its panel), then the clicks: both built with viser's own message classes
    camera = _messages.ViewerCameraMessage(
        wxyz=(1.0, 0.0, 0.0, 0.0), position=(0.1, 0.1, 0.1), fov=1.0, near=0.001,
        far=100.0, image_height=600, image_width=800, look_at=(0.0, 0.0, 0.0),
        up_direction=(0.0, 0.0, 1.0))

    def click(uuid: str) -> bytes:
        return msgspec.msgpack.encode(_messages.GuiUpdateMessage(
            uuid=uuid, updates={"value": True}).as_serializable_dict())

    async def settle(ws, seconds: float) -> None:  # read what the server sends meanwhile
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                await asyncio.wait_for(ws.recv(), max(0.01, end - time.monotonic()))
            except TimeoutError:
                return

    async def go() -> str:
        before = set(console.panels)
        async with websockets.connect(f"ws://127.0.0.1:{port}{path}",
                                      subprotocols=["viser-v1.1.1"], open_timeout=10,
                                      max_size=None) as ws:
            await ws.send(msgspec.msgpack.encode(camera.as_serializable_dict()))
            for _ in range(30):
                await settle(ws, 0.1)
                if set(console.panels) - before:
                    break
            else:
                return "no panel"
            panel = console.panels[(set(console.panels) - before).pop()]
            await ws.send(click(panel.paths.delete._impl.uuid))
            for _ in range(30):  # the confirmation, if the click is taken (a busy server)
                await settle(ws, 0.1)
                if panel.modal_buttons.get("Delete") is not None:
                    break
            confirm = panel.modal_buttons.get("Delete")
            if confirm is not None:
                await ws.send(click(confirm._impl.uuid))
                await settle(ws, 1.0)
                return "confirmed"
        return "panel"

    return asyncio.run(go())


@pytest.mark.parametrize("token", [None, "s3cret"])
def test_a_raw_websocket_client_cannot_delete_without_the_token(tmp_path, token):
    import httpx

    settings = make_settings(tmp_path, viser_enabled=True, api_token=token)
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    doc = {"format": "seamteach-path/1", "points": [
        {"p": [0.0, float(y), 0.0], "n": [0.0, 0.0, 1.0]} for y in range(5)]}
    with LiveServer(settings) as srv, httpx.Client(base_url=srv.url, timeout=30) as api:
        pid = api.post("/api/paths", json={"name": "kept", "document": doc},
                       headers=headers).json()["id"]
        console = srv.app.state.console
        # straight to viser, past the relay: refused before any message acts
        with pytest.raises(websockets.exceptions.ConnectionClosed):
            _attack(console, console.port)
        assert api.get(f"/api/paths/{pid}").status_code == 200
        got = _attack(console, srv.port, "/console/")  # through the relay: a panel
        if token is None:  # the unprotected default: the loopback acts (documented)
            assert got == "confirmed"
            deadline = time.monotonic() + 10.0  # (the deletion commits on its own thread)
            while api.get(f"/api/paths/{pid}").status_code != 404 and \
                    time.monotonic() < deadline:
                time.sleep(0.1)
            assert api.get(f"/api/paths/{pid}").status_code == 404
        else:  # not logged in: refused (already the first click), the path stays
            assert got == "panel"
            assert api.get(f"/api/paths/{pid}").status_code == 200
