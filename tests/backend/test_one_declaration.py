"""A parameter is declared once, beside the core dataclass that uses it, and REST, the
console and the CLI follow: a fresh interpreter whose ``core/export/_base.py`` is edited
on import (the weld speed's default 10 → 7 mm/s and its upper bound 10000 → 123) sees the
new figures in the REST model (its JSON schema and its 422), in the console's number field
and in the CLI's default and refusal — nothing else was touched."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.database_free

PROBE = r'''
import importlib.abc, importlib.machinery, json, sys

OLD = b"speed_mm_s: float = bounded(10.0, 0.0, 10000.0, lo_open=True)"
NEW = b"speed_mm_s: float = bounded(7.0, 0.0, 123.0, lo_open=True)"


class Edited(importlib.machinery.SourceFileLoader):
    def get_code(self, fullname):  # from the edited source, never a cached .pyc
        source = self.get_data(self.path)
        assert OLD in source, "the declaration moved: update this test"
        return self.source_to_code(source.replace(OLD, NEW), self.path)


class Finder(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name != "core.export._base":
            return None
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        spec.loader = Edited(name, spec.origin)
        return spec


sys.meta_path.insert(0, Finder())
from typer.testing import CliRunner

from backend.cli import app
from backend.schemas import ExportRequest
from frontend.fields import limits

schema = ExportRequest.model_json_schema()
out = {"rest": schema["properties"]["speed_mm_s"],
       "console": limits(schema, "speed_mm_s", 0.1).__dict__}
try:
    ExportRequest(speed_mm_s=124.0)
    out["refused"] = None
except ValueError as exc:
    out["refused"] = str(exc)
doc = sys.argv[1]
run = CliRunner().invoke(app, ["export", doc, "--out", sys.argv[2], "--format", "csv",
                               "--speed", "124"])
out["cli_refusal"] = run.output
default = CliRunner().invoke(app, ["export", "--help"])
out["cli_help"] = default.output
print("RESULT " + json.dumps(out))
'''


def test_the_weld_speed_is_declared_once_and_rest_console_and_cli_follow(tmp_path):
    doc = tmp_path / "p.json"
    doc.write_text(json.dumps({"format": "seamteach-path/1", "points": [
        {"p": [0.0, float(y), 0.0], "n": [0.0, 0.0, 1.0]} for y in range(5)]}))
    r = subprocess.run([sys.executable, "-c", PROBE, str(doc), str(tmp_path / "out.csv")],
                       cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(next(line for line in r.stdout.splitlines()
                          if line.startswith("RESULT "))[len("RESULT "):])
    assert out["rest"]["default"] == 7.0 and out["rest"]["maximum"] == 123.0
    assert out["rest"]["exclusiveMinimum"] == 0.0
    assert out["console"] == {"default": 7.0, "lo": 0.1, "hi": 123.0}
    assert out["refused"] is not None and "123" in out["refused"]
    assert "123" in out["cli_refusal"] and "speed" in out["cli_refusal"]
    help_text = " ".join(out["cli_help"].replace("│", " ").split())
    assert "--speed <float> Weld speed, mm/s. [default: 7.0]" in help_text
    assert not (tmp_path / "out.csv").exists()  # refused, nothing written
