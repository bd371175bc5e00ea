"""``seamteach inspect``: the verdict of a path file and the report files, the exit code
by the verdict; bad options name the option."""

from __future__ import annotations

import csv
import io
import json

from typer.testing import CliRunner

from backend.cli import app as cli
from tests.backend.inspection_data import seam_document

runner = CliRunner()


def _path(tmp_path, **kw) -> str:
    f = tmp_path / "door.json"
    f.write_text(json.dumps(seam_document(**kw)))
    return str(f)


def test_a_seam_out_of_window_exits_3_with_its_stretches(tmp_path):
    spec = tmp_path / "spec.json"
    spec.write_text(json.dumps({"name": "door", "thickness_mm": 1.0,
                                "limits": {"gap": {"constant_mm": 0.05},
                                           "step": {"constant_mm": 0.3}}}))
    out = tmp_path / "r.json"
    r = runner.invoke(cli, ["inspect", _path(tmp_path), "--spec", str(spec), "--out", str(out),
                            "--operator", "night shift"])
    assert r.exit_code == 3, r.output
    assert "NO-GO" in r.output and "step out of window 19.84–35.16 mm" in r.output
    rep = json.loads(out.read_text())
    assert rep["verdict"] == "no-go" and rep["traceability"]["operator"] == "night shift"
    assert [w["quantity"] for w in rep["stretches"]] == ["step", "gap", "gap"]


def test_a_seam_within_the_window_exits_0_and_writes_each_report(tmp_path):
    path = _path(tmp_path, bridged=None)
    for suffix in ("pdf", "html", "csv"):
        out = tmp_path / f"r.{suffix}"
        r = runner.invoke(cli, ["inspect", path, "--preset", "iso5817", "--level", "D",
                                "--thickness", "1", "--out", str(out)])
        assert r.exit_code == 0, r.output  # step 0.4 ≤ 0.45 (D at 1 mm): go
        assert "GO" in r.output and "rules of thumb" in r.output
    assert (tmp_path / "r.pdf").read_bytes().startswith(b"%PDF")
    assert "Plotly.newPlot" in (tmp_path / "r.html").read_text()
    rows = list(csv.DictReader(io.StringIO((tmp_path / "r.csv").read_text())))
    assert len(rows) == 201 and rows[0]["seam_verdict"] == "go"


def test_bad_options_name_the_option(tmp_path):
    path = _path(tmp_path)
    r = runner.invoke(cli, ["inspect", path])
    assert r.exit_code == 2 and "--spec" in r.output
    r = runner.invoke(cli, ["inspect", path, "--gap-max", "0.05"])
    assert r.exit_code == 2 and "thickness_mm" in r.output
    r = runner.invoke(cli, ["inspect", path, "--preset", "iso5817", "--thickness", "1",
                            "--out", str(tmp_path / "r.docx")])
    assert r.exit_code == 2 and "--out" in r.output
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    r = runner.invoke(cli, ["inspect", str(bad), "--preset", "iso5817", "--thickness", "1"])
    assert r.exit_code == 2 and "error" in r.output
