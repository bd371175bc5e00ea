"""The console's doors, probed as an attacker would with raw websocket clients against a
real server on the loopback: no share tunnel ever opens, the internal viser port lets in
nothing but the relay, and wrong tokens are limited per address across reconnects."""

from __future__ import annotations

import asyncio

import httpx
import pytest
from viser import _messages

from tests.backend.conftest import LiveServer, make_settings
from tests.backend.viser_wire import CAMERA, RawClient

DOC = {"format": "seamteach-path/1", "points": [
    {"p": [0.0, float(y), 0.0], "n": [0.0, 0.0, 1.0]} for y in range(5)]}


@pytest.fixture
def tunnel_spy(monkeypatch):
    """Every ViserTunnel viser would construct (none may be)."""
    import viser._viser

    made: list[tuple] = []

    class Spy:
        def __init__(self, *args: object, **kwargs: object) -> None:
            made.append(args)

        def __getattr__(self, name: str) -> object:
            return lambda *a, **k: None

    monkeypatch.setattr(viser._viser, "ViserTunnel", Spy)
    return made


@pytest.mark.parametrize("token", [None, "s3cret"])
def test_no_share_tunnel_opens_whatever_a_client_sends(tmp_path, tunnel_spy, token):
    with LiveServer(make_settings(tmp_path, viser_enabled=True, api_token=token)) as srv:
        console = srv.app.state.console
        relay = srv.url.replace("http://", "ws://") + "/console/"

        async def go() -> list[dict]:
            async with RawClient(relay) as c:  # no token, no login, no Origin header
                await c.send(CAMERA)
                await c.until(lambda c: c.widget("Log in" if token else "Start teaching")
                              is not None)
                await c.send(_messages.ShareUrlRequest())
                await c.pump(1.5)
                await c.send(_messages.ShareUrlDisconnect())
                await c.pump(0.5)
                return c.messages

        received = asyncio.run(go())
        assert tunnel_spy == []
        assert not any(m.get("type") == "ShareUrlUpdated" and m.get("share_url")
                       for m in received)
        # the server's own call refuses too (no code path may publish the console)
        with pytest.raises(PermissionError):
            console.server.request_share_url()
        assert tunnel_spy == []


def test_the_internal_port_lets_in_only_the_relay(tmp_path, tunnel_spy):
    """A page on another site connects straight to viser's port (no token configured)
    while the operator's browser is connected through the relay: nothing it sends acts —
    not the operator's buttons (even knowing their ids), no start, no delete, no share
    tunnel — and it is closed; a forged secret is no better."""
    with LiveServer(make_settings(tmp_path, viser_enabled=True)) as srv, \
            httpx.Client(base_url=srv.url, timeout=30) as api:
        console = srv.app.state.console
        pid = api.post("/api/paths", json={"name": "kept", "document": DOC}).json()["id"]
        direct = f"ws://127.0.0.1:{console.port}/"
        relay = srv.url.replace("http://", "ws://") + "/console/"
        good = console.relay_headers("127.0.0.1")
        forged = {k: v[:-1] + ("x" if v[-1] != "x" else "y") for k, v in good.items()}

        async def attack(headers: dict | None, uuids: list[str]) -> RawClient:
            async with RawClient(direct, origin="http://evil.example", headers=headers) as c:
                await c.send(CAMERA)
                await c.send(_messages.ShareUrlRequest())
                for uuid in uuids:
                    await c.send(_messages.GuiUpdateMessage(uuid=uuid,
                                                            updates={"value": True}))
                await c.pump(2.0)
                return c

        async def go() -> list[RawClient]:
            async with RawClient(relay) as operator:
                await operator.send(CAMERA)
                # the panel's controls arrive while it is built; it is registered once
                # built (every tab): wait for both
                assert await operator.until(lambda c: c.widget("Start teaching") is not None
                                            and bool(console.panels))
                panel_id, panel = next(iter(console.panels.items()))
                uuids = [panel.teach.start._impl.uuid, panel.paths.delete._impl.uuid]
                attackers = [await attack(None, uuids), await attack(forged, uuids)]
                assert list(console.panels) == [panel_id]  # none built for them
                return attackers

        refused_before = console.gate.refusals
        attackers = asyncio.run(go())
        assert all(c.closed for c in attackers)
        assert console.gate.refusals == refused_before + 2
        assert api.get("/api/status").json()["state"] == "idle"
        assert api.get(f"/api/paths/{pid}").status_code == 200
        assert tunnel_spy == []


def test_wrong_tokens_are_limited_per_address_across_reconnects(tmp_path, caplog):
    """The brute force of the issue: a new websocket after every few guesses. The count
    is kept by address: after 5 wrong tokens even the right one is refused (locked out),
    and every failure is logged."""
    token = "the real token"
    with LiveServer(make_settings(tmp_path, viser_enabled=True, api_token=token)) as srv:
        console = srv.app.state.console
        relay = srv.url.replace("http://", "ws://") + "/console/"
        answers: list[str] = []

        async def guesses(n: int, start: int) -> None:
            async with RawClient(relay) as c:
                await c.send(CAMERA)
                for k in range(n):
                    answers.append(await c.login(f"guess {start + k}"))

        caplog.set_level("WARNING", logger="seamteach.console")
        for round_ in range(3):  # 3 connections, 2 guesses each: 6 wrong tokens
            asyncio.run(guesses(2, 2 * round_))
        assert answers[:4] == ["Wrong token"] * 4
        assert answers[4] == "Login refused"  # the 5th: locked out
        assert console.logins.failures == 5  # the 6th was not even checked
        assert sum("failed login from 127.0.0.1" in r.getMessage()
                   for r in caplog.records) == 5

        async def right() -> str:
            async with RawClient(relay) as c:
                await c.send(CAMERA)
                return await c.login(token)

        assert asyncio.run(right()) == "Login refused"  # still locked out
        assert not console.logged_in


def test_malformed_messages_do_not_flood_the_log(tmp_path, caplog):
    """Garbage, foreign types, text frames and well-formed messages with wrong values:
    none ends the operator's connection with a traceback or logs one per message."""
    caplog.set_level("DEBUG")
    with LiveServer(make_settings(tmp_path, viser_enabled=True)) as srv:
        relay = srv.url.replace("http://", "ws://") + "/console/"
        import msgspec

        async def go() -> RawClient:
            async with RawClient(relay) as c:
                await c.send(CAMERA)
                assert await c.until(lambda c: c.widget("Start teaching") is not None)
                start = str(c.widget("Start teaching"))
                bad: list[bytes | str] = [
                    b"\x00garbage", "a text frame", msgspec.msgpack.encode([1, 2, 3]),
                    msgspec.msgpack.encode({"type": "NoSuchMessage"}),
                    msgspec.msgpack.encode({"type": "GuiUpdateMessage", "uuid": 5,
                                            "updates": "x"}),
                    msgspec.msgpack.encode({"type": "ViewerCameraMessage"}),
                    msgspec.msgpack.encode(_messages.GuiUpdateMessage(
                        uuid=start, updates={"no_such_prop": 1}).as_serializable_dict()),
                ]
                for _ in range(20):
                    for message in bad:
                        await c.send(message)
                await c.pump(2.0)
                assert not c.closed  # the operator's console goes on
                await c.send(CAMERA)
                await c.pump(0.5)
                return c

        asyncio.run(go())
    tracebacks = [r for r in caplog.records if r.exc_info or "Traceback" in r.getMessage()
                  or "never retrieved" in r.getMessage()]
    assert not tracebacks, [r.getMessage() for r in tracebacks][:3]
    noted = [r for r in caplog.records if r.name == "seamteach.console"]
    assert 1 <= len(noted) <= 3, [r.getMessage() for r in noted]
