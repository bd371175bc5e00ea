"""A parameter is declared once, beside the core code that uses it, and REST, the console
and the CLI follow: a fresh interpreter whose core module is edited on import (a default
and an upper bound changed, nothing else touched) shows the new figures in the REST model
(its JSON schema and its refusal), in the console's number field and in the CLI's default
and refusal. For the weld speed (core.export.ExportOptions) and the teaching travel speed
(core.teach.sources)."""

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

MODULE, OLD, NEW, MODEL, FIELD, COMMAND, TOO_BIG = json.loads(sys.argv[1])


class Edited(importlib.machinery.SourceFileLoader):
    def get_code(self, fullname):  # from the edited source, never a cached .pyc
        source = self.get_data(self.path).decode()
        assert OLD in source, "the declaration moved: update this test"
        return self.source_to_code(source.replace(OLD, NEW), self.path)


class Finder(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name != MODULE:
            return None
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        spec.loader = Edited(name, spec.origin)
        return spec


sys.meta_path.insert(0, Finder())
from typer.testing import CliRunner

import backend.schemas
from backend.cli import app
from frontend.fields import limits

model = getattr(backend.schemas, MODEL)
schema = model.model_json_schema()
out = {"rest": schema["properties"][FIELD], "console": limits(schema, FIELD, 0.1).__dict__}
try:
    model(**{FIELD: TOO_BIG})
    out["refused"] = None
except ValueError as exc:
    out["refused"] = str(exc)
run = CliRunner().invoke(app, [*COMMAND, "--speed", str(TOO_BIG)])
out["cli_refusal"] = run.output
out["cli_help"] = CliRunner().invoke(app, [COMMAND[0], "--help"]).output
print("RESULT " + json.dumps(out))
'''


def _probe(tmp_path: Path, *case: object) -> dict:
    r = subprocess.run([sys.executable, "-c", PROBE, json.dumps(case)], cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(next(line for line in r.stdout.splitlines()
                           if line.startswith("RESULT "))[len("RESULT "):])


def test_the_weld_speed_is_declared_once_and_rest_console_and_cli_follow(tmp_path):
    doc = tmp_path / "p.json"
    doc.write_text(json.dumps({"format": "seamteach-path/1", "points": [
        {"p": [0.0, float(y), 0.0], "n": [0.0, 0.0, 1.0]} for y in range(5)]}))
    out = _probe(tmp_path, "core.export._base",
                 "speed_mm_s: float = bounded(10.0, 0.0, 10000.0, lo_open=True,",
                 "speed_mm_s: float = bounded(7.0, 0.0, 123.0, lo_open=True,",
                 "ExportRequest", "speed_mm_s",
                 ["export", str(doc), "--out", str(tmp_path / "out.csv"), "-f", "csv"], 124.0)
    assert out["rest"]["default"] == 7.0 and out["rest"]["maximum"] == 123.0
    assert out["rest"]["exclusiveMinimum"] == 0.0
    assert out["console"] == {"default": 7.0, "lo": 0.1, "hi": 123.0}
    assert out["refused"] is not None and "123" in out["refused"]
    assert "123" in out["cli_refusal"] and "speed" in out["cli_refusal"]
    help_text = " ".join(out["cli_help"].replace("│", " ").split())
    assert "--speed <float> The weld speed (mm/s). [default: 7.0]" in help_text
    assert not (tmp_path / "out.csv").exists()  # refused, nothing written


def test_the_travel_speed_is_declared_once_and_rest_console_and_cli_follow(tmp_path):
    out = _probe(tmp_path, "core.teach.sources",
                 "TRAVEL_SPEED_MM_MIN = 2300.0\nTRAVEL_SPEED_BOUNDS = Bounds(100.0, 20000.0)",
                 "TRAVEL_SPEED_MM_MIN = 1700.0\nTRAVEL_SPEED_BOUNDS = Bounds(100.0, 1800.0)",
                 "StartTeaching", "speed_mm_min",
                 ["teach", "--out", str(tmp_path / "p.json")], 1900.0)
    assert out["rest"]["default"] == 1700.0 and out["rest"]["maximum"] == 1800.0
    assert out["console"] == {"default": 1700.0, "lo": 100.0, "hi": 1800.0}
    assert out["refused"] is not None and "1800" in out["refused"]
    assert "1800" in out["cli_refusal"] and "--speed" in out["cli_refusal"]
    help_text = " ".join(out["cli_help"].replace("│", " ").split())
    assert "[default: 1700.0]" in help_text
    assert not (tmp_path / "p.json").exists()
