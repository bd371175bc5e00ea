"""``seamteach export``: the same program as REST for the same options and cell setup;
bad options name the field."""

from __future__ import annotations

import json

import numpy as np
from typer.testing import CliRunner

from backend.cli import app
from tests.core import export_readers as rd

runner = CliRunner()


def _path_file(tmp_path):
    y = np.arange(0.0, 31.0)
    doc = {"format": "seamteach-path/1", "points": [
        {"p": [float(2 * np.sin(v / 10)), float(v), 0.0], "n": [0.0, 0.0, 1.0]} for v in y]}
    f = tmp_path / "seam.json"
    f.write_text(json.dumps(doc))
    return f, doc


def test_cli_export_matches_rest_with_the_cell_setup(tmp_path, client):
    f, doc = _path_file(tmp_path)
    setup = {"tool": {"tcp": {"position_mm": [0, 0, 400], "rpy_deg": [0, 10, 0]},
                      "mass_kg": 4.0},
             "work_object": {"pose": {"position_mm": [500, 0, 200], "rpy_deg": [0, 0, 90]}}}
    cell = tmp_path / "cell.json"
    cell.write_text(json.dumps(setup))
    r = runner.invoke(app, ["export", str(f), "--out", str(tmp_path), "--format", "fanuc",
                            "--cell", str(cell), "--speed", "12.5"])
    assert r.exit_code == 0, r.output
    assert "targets" in r.output and "exact stops" in r.output
    cli_text = (tmp_path / "SEAM.ls").read_text()
    assert "75cm/min" in cli_text
    # the same program over REST with the same setup stored
    assert client.put("/api/cell", json=setup).status_code == 200
    pid = client.post("/api/paths", json={"name": "seam", "document": doc}).json()["id"]
    rest = client.get(f"/api/paths/{pid}/export", params={"format": "fanuc",
                                                          "speed_mm_s": 12.5}).text

    def body(text):  # the same but for the dates and the stored setup's version
        return [line for line in text.splitlines()
                if "DATE" not in line and "cell setup" not in line]

    assert body(cli_text) == body(rest)
    prog = rd.read_fanuc("SEAM.ls", cli_text.encode())
    assert np.allclose(prog.T_base_work[:3, 3], [500, 0, 200], atol=1e-3)


def test_cli_export_bad_input_names_the_field(tmp_path):
    f, _ = _path_file(tmp_path)
    r = runner.invoke(app, ["export", str(f), "--out", str(tmp_path), "--speed", "0"])
    assert r.exit_code != 0 and "speed_mm_s" in r.output
    r = runner.invoke(app, ["export", str(f), "--out", str(tmp_path), "--format", "pdf"])
    assert r.exit_code != 0 and "format" in r.output
    bad = tmp_path / "cell.json"
    bad.write_text(json.dumps({"tool": {"mass_kg": -1}}))
    r = runner.invoke(app, ["export", str(f), "--out", str(tmp_path), "--cell", str(bad)])
    assert r.exit_code != 0 and "mass_kg" in r.output
    broken = tmp_path / "broken.json"
    broken.write_text("{")
    r = runner.invoke(app, ["export", str(broken), "--out", str(tmp_path)])
    assert r.exit_code == 2 and "error" in r.output
