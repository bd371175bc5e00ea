"""The installation's URDF (often a third-party file) is read as plain XML: nothing in it is
evaluated (no xacro ``$(env …)``, no ``${load_yaml(…)}``), a DOCTYPE or ENTITY is refused,
nothing is written to the temporary folder, what the file says stays out of the public
``GET /api/robots`` (the server's log has it), and a failure is remembered until the file
changes. The good file solves as the model it copies."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from core.robots import load_model
from core.robots.kinematics import read_urdf_chain
from tests.backend.conftest import make_settings

pytestmark = pytest.mark.database_free  # (GET /api/robots reads no table)

IRB140 = Path(__file__).parents[2] / "core" / "robots" / "data" / "irb140.urdf"
TOKEN = "s3cret-token-never-shown"
SECRET = "contents-of-a-private-file"


def _hostile(tmp_path: Path, kind: str) -> str:
    text = IRB140.read_text()
    secret = tmp_path / "private.yaml"
    secret.write_text(f"value: {SECRET}\n")
    first = text.index('xyz="', text.index("<joint"))
    end = text.index('"', first + 5)
    if kind.startswith("inertial-"):  # where the chain's reader never looks
        value = "$(env SEAMTEACH_API_TOKEN)" if kind == "inertial-env" else \
            f"${{load_yaml('{secret}')['value']}}"
        assert '<link name="base_link"/>' in text
        return text.replace('<link name="base_link"/>', (
            f'<link name="base_link"><inertial><mass value="{value}"/>'
            '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>'))
    inject = {"env": "$(env SEAMTEACH_API_TOKEN) 0 0",
              "yaml": f"${{load_yaml('{secret}')['value']}} 0 0",
              "expression": "${pi/2} 0 0"}.get(kind)
    if inject is not None:
        return text[:first + 5] + inject + text[end:]
    return ('<?xml version="1.0"?>\n<!DOCTYPE robot [<!ENTITY leak SYSTEM '
            f'"file://{secret}">]>\n' + text.split("?>", 1)[-1].replace(
                "<robot ", "<robot note=\"&leak;\" ", 1))


@pytest.mark.parametrize("kind", ["env", "yaml", "expression", "entity", "inertial-env",
                                  "inertial-yaml"])
def test_a_hostile_urdf_is_refused_and_leaks_nothing(tmp_path, monkeypatch, kind, caplog):
    """Substitutions on the chain are not numbers (refused); elsewhere (an inertial, which
    the chain's reader never reads) they are text nobody evaluates (the model loads)."""
    import core.robots.models as models

    urdf = tmp_path / "robot.urdf"
    urdf.write_text(_hostile(tmp_path, kind))
    monkeypatch.setenv("SEAMTEACH_API_TOKEN", TOKEN)  # (what xacro's $(env) would read)
    loads: list[str] = []
    real = models._load
    monkeypatch.setattr(models, "_load", lambda *a: loads.append(a[0]) or real(*a))
    before = set(os.listdir(tempfile.gettempdir()))
    settings = make_settings(tmp_path / "data", robot_urdf=urdf, api_token=TOKEN)
    with TestClient(create_app(settings)) as client:
        for _ in range(3):
            r = client.get("/api/robots")
            assert r.status_code == 200
            info = {m["key"]: m for m in r.json()}["urdf"]
            assert TOKEN not in r.text and SECRET not in r.text
            if kind.startswith("inertial-"):
                assert info["available"] is True, info
                continue
            assert info["available"] is False
            assert "robot.urdf" in info["reason"] and "log" in info["reason"]
    assert loads.count("urdf") == 1  # remembered: asking again reads nothing
    assert set(os.listdir(tempfile.gettempdir())) - before == set()  # nothing written
    if not kind.startswith("inertial-"):
        assert "robot urdf" in caplog.text  # what is wrong: in the server's log
        with pytest.raises(ValueError):
            read_urdf_chain(urdf.read_text())


def test_a_failure_is_remembered_until_the_file_changes_and_a_plain_urdf_solves(tmp_path):
    urdf = tmp_path / "robot.urdf"
    urdf.write_text(_hostile(tmp_path, "expression"))
    with TestClient(create_app(make_settings(tmp_path / "data", robot_urdf=urdf))) as client:
        info = {m["key"]: m for m in client.get("/api/robots").json()}["urdf"]
        assert info["available"] is False
        urdf.write_text(IRB140.read_text() + "\n")  # fixed: another size and time
        info = {m["key"]: m for m in client.get("/api/robots").json()}["urdf"]
        assert info["available"] is True, info
    mine, theirs = load_model("urdf", urdf_path=urdf), load_model("irb140")
    assert np.allclose(mine.limits_deg, theirs.limits_deg)
    rng = np.random.default_rng(7)
    for q in rng.uniform(-1.0, 1.0, (5, 6)):  # the same pose from the same joints
        T = theirs.arm.chain.forward(q[None])[0][0]
        assert np.allclose(mine.arm.chain.forward(q[None])[0][0], T)
        sols = mine.arm.solve(T, seed=q + 0.05)
        assert any(np.allclose(s, q, atol=1e-6) for s in sols), (q, sols)
