"""Every built-in workpiece the console offers can be started, from REST and from the
console's panel alike (one list: core.sim.workpieces.WORKPIECES); another name is a 422
naming the field."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.schemas import StartTeaching
from core.sim.workpieces import HARD, WORKPIECES
from tests.backend.conftest import make_settings, wait_state
from tests.frontend.conftest import FakeClient, FakeEvent, open_test_panel


def test_rest_takes_every_workpiece_and_refuses_others(client):
    schema = client.get("/openapi.json").json()["components"]["schemas"]
    assert schema["SimulatedSourceSpec"]["properties"]["workpiece"]["enum"] == \
        list(WORKPIECES)
    for name in WORKPIECES:  # the model REST and the console validate with
        StartTeaching.model_validate({"source": {"kind": "simulated", "workpiece": name}})
    r = client.post("/api/teach/start", json={"source": {"kind": "simulated",
                                                         "workpiece": "teapot"}})
    assert r.status_code == 422 and "workpiece" in str(r.json()["detail"][0]["loc"])


@pytest.mark.parametrize("workpiece", ["narrowing", "lifted"])  # a hard one, a basic one
def test_a_workpiece_starts_over_rest(client, workpiece):
    r = client.post("/api/teach/start", json={"source": {
        "kind": "simulated", "workpiece": workpiece, "realtime": False}})
    assert r.status_code in (200, 202), r.text
    assert client.get("/api/status").json()["state"] != "idle"
    client.post("/api/teach/stop")
    wait_state(client, ("done", "error", "stopped"))


def test_every_workpiece_the_console_offers_is_accepted_and_one_starts(tmp_path):
    with TestClient(create_app(make_settings(tmp_path, viser_enabled=True))) as client:
        console = client.app.state.console
        panel, _ = open_test_panel(console)
        assert list(panel.teach.workpiece.options) == list(WORKPIECES)
        for name in panel.teach.workpiece.options:  # what the panel would send: accepted
            panel.teach.workpiece.value = name
            StartTeaching.model_validate({"source": panel.teach.source_request("simulated")})
        panel.teach.workpiece.value = HARD[0]  # (refused before: 5 of the 10)
        browser = FakeClient()
        assert panel.run(panel.teach.on_start, FakeEvent(client=browser)), browser.errors
        assert client.get("/api/status").json()["state"] != "idle"
        client.post("/api/teach/stop")
        wait_state(client, ("done", "error", "stopped"))
