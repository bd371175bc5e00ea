"""The public entry points of core and calibration document their parameters and returns
in one structured style (numpydoc: ``Parameters`` / ``Returns`` sections, each parameter
named with its shape or type, frame and unit in its text)."""

from __future__ import annotations

import importlib
import inspect
import re

import pytest

ENTRY_POINTS = [
    "core.vision.groove:detect_groove", "core.vision.laser:extract_stripes",
    "core.vision.laser:triangulate", "core.vision.fusion:fuse",
    "core.vision.fusion:laser_near", "core.vision.fusion:to_workpiece",
    "core.teach.session:TeachingSession", "core.teach.path:process",
    "core.export:export_path", "core.export.motion:plan_motion",
    "core.inspect.path:inspect_path", "calibration.intrinsics:calibrate_intrinsics",
    "calibration.laser_planes:calibrate_laser_planes", "calibration.laser_planes:board_pose",
    "calibration.hand_eye:stage_hand_eye", "calibration.hand_eye:robot_hand_eye",
    "core.robots.check:check_plan", "core.robots.program:check_program",
]

UNITS = re.compile(r"\b(mm|px|deg|degrees|rad|s|DN|mm/s|unit|%)\b|°|frame")


def _sections(doc: str) -> dict[str, str]:
    parts = re.split(r"^(\w[\w ]*)\n-{3,}$", doc, flags=re.M)
    return {parts[i].strip(): parts[i + 1] for i in range(1, len(parts) - 1, 2)}


@pytest.mark.parametrize("where", ENTRY_POINTS)
def test_an_entry_point_documents_every_parameter_and_its_return(where):
    module, name = where.split(":")
    obj = getattr(importlib.import_module(module), name)
    doc = inspect.getdoc(obj) or ""
    sections = _sections(doc)
    assert "Parameters" in sections, f"{where}: no Parameters section"
    target = obj.__init__ if inspect.isclass(obj) else obj
    params = [p for p in inspect.signature(target).parameters if p != "self"]
    listed = re.findall(r"^(\w+(?:, \w+)*) :", sections["Parameters"], re.M)
    named = {n for entry in listed for n in entry.split(", ")}
    assert set(params) <= named, f"{where}: undocumented {sorted(set(params) - named)}"
    if not inspect.isclass(obj):
        assert "Returns" in sections, f"{where}: no Returns section"
    # arrays carry their shape, and the text says the unit or frame of what they hold
    assert UNITS.search(doc), f"{where}: no unit or frame named"
    for entry in re.findall(r"^\w+ : (\(.*?\)) ", sections["Parameters"], re.M):
        assert re.fullmatch(r"\((\w+|\d+)(, (\w+|\d+))*,?\)", entry), (where, entry)
