"""Text that reaches a robot program is code: every free text a client can store or send
(the cell's controller names, the path's name and notes, the export's program name) in
every format is read back from the program and commands nothing — the program differs
from one made with harmless text only inside comments, and the independent readers find
the same motion; the weld data names, written as code, are refused (422 naming the
field) unless they are RAPID names."""

from __future__ import annotations

import io
import re
import zipfile

import numpy as np
import pytest

from tests.backend.test_cell import _path

#: line breaks of every kind, control characters, the comment ends of each controller,
#: each followed by an instruction of some controller
HOSTILE = [
    "c\nMoveAbsJ [[0,0,0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]],v5000,fine,tool0;",
    "c\r\nmovej([0,0,0,0,0,0], a=9, v=9)",
    "c\rG0 Z-500",
    "c\u2028PTP {A1 0}\u2029LIN {X 0}\u0085MOVJ VJ=100.00",
    "c ) G0 Z-500 ( x",
    "c ; J P[1] 100% FINE ;\x0bL P[2] 2000mm/sec FINE ;",
    "c\x1b[2J\x7f\u202eEND\u2066\x1f",  # (NUL: refused when stored)
]
#: per format, how a comment line starts (after FANUC's line numbers)
COMMENT = {"abb": "!", "kuka": ";", "fanuc": "!", "yaskawa": "'", "urscript": "#",
           "gcode": "(", "gcode5": "(", "csv": None, "json": None}
FORMATS = list(COMMENT)


def _text(content: bytes) -> list[str]:
    if content[:2] == b"PK":
        with zipfile.ZipFile(io.BytesIO(content)) as z:
            return [line for name in sorted(z.namelist())
                    for line in z.read(name).decode("ascii").split("\n")]
    return content.decode("utf-8").split("\n")


def _export(client, pid: int, fmt: str, **params) -> list[str]:
    r = client.get(f"/api/paths/{pid}/export", params={"format": fmt, **params})
    assert r.status_code == 200, r.text
    return _text(r.content)


def _only_comments_differ(fmt: str, harmless: list[str], hostile: list[str]) -> None:
    assert len(hostile) == len(harmless), f"{fmt}: the text added lines"
    for a, b in zip(harmless, hostile, strict=True):
        if _shape(a) == _shape(b) and not _is_comment(fmt, a):
            continue  # only a word differs: the program's name, as a safe identifier
        if a == b:
            continue
        marker = COMMENT[fmt]
        assert marker is not None, f"{fmt}: free text changed a data line: {b!r}"
        for line in (a, b):
            body = re.sub(r"^\s*\d+:\s*", "", line).lstrip()
            assert body.startswith(marker), f"{fmt}: not a comment: {line!r}"
        b_body = re.sub(r"^\s*\d+:\s*", "", b).lstrip()
        assert all(" " <= ch <= "~" for ch in b), f"{fmt}: a control character: {b!r}"
        if fmt.startswith("gcode"):  # one comment: no parenthesis inside it
            assert b_body.count("(") == 1 and b_body.rstrip().endswith(")") and \
                b_body.count(")") == 1, b
        if fmt == "fanuc":  # the statement ends at the one ';' at the end
            assert b_body.rstrip().endswith(";") and b_body.count(";") == 1, b


def _shape(line: str) -> str:
    """The line with every word (letters, digits, _) as W: its punctuation and spaces."""
    return re.sub(r"[A-Za-z0-9_]+", "W", line)


def _is_comment(fmt: str, line: str) -> bool:
    marker = COMMENT[fmt]
    return marker is not None and re.sub(r"^\s*\d+:\s*", "", line).lstrip().startswith(
        marker)


@pytest.mark.parametrize("fmt", FORMATS)
def test_free_text_never_becomes_an_instruction(client, fmt):
    pid = _path(client)
    base = client.get("/api/cell").json()["setup"]

    def program(text: str) -> list[str]:
        assert client.put("/api/cell", json={**base, "controllers": {fmt: text}}
                          ).status_code == 200
        assert client.patch(f"/api/paths/{pid}", json={"notes": text}).status_code == 200
        named = client.post("/api/paths", json={"name": text + str(len(text)), "document":
                                                client.get(f"/api/paths/{pid}").json()[
                                                    "document"]})
        assert named.status_code == 201, named.text
        lines = _export(client, named.json()["id"], fmt)  # the path's name as program name
        client.delete(f"/api/paths/{named.json()['id']}")
        return lines + _export(client, pid, fmt, name=text)  # an explicit program name

    harmless = program("controller seven")
    for text in HOSTILE:
        _only_comments_differ(fmt, harmless, program(text))
    if fmt in ("abb", "kuka", "fanuc", "yaskawa", "urscript", "gcode", "gcode5"):
        assert any("controller seven" in line for line in harmless)  # it is written


def test_the_motion_read_back_is_the_same(client):
    """The independent readers (tests/core/export_readers) see the same targets."""
    from tests.core import export_readers as rd

    pid = _path(client)
    base = client.get("/api/cell").json()["setup"]
    readers = {"abb": lambda c: rd.read_abb(c.decode()),
               "urscript": lambda c: rd.read_urscript(c.decode()),
               "gcode": lambda c: rd.read_gcode(c.decode(), five=False),
               "kuka": rd.read_kuka}
    for fmt, read in readers.items():
        moves = []
        for text in ("controller seven", HOSTILE[0], HOSTILE[2], HOSTILE[4]):
            client.put("/api/cell", json={**base, "controllers": {fmt: text}})
            r = client.get(f"/api/paths/{pid}/export", params={"format": fmt, "name": text})
            moves.append(np.array([m.p for m in read(r.content).moves if m.p is not None]))
        for m in moves[1:]:
            assert m.shape == moves[0].shape and np.allclose(m, moves[0]), fmt


@pytest.mark.parametrize("field", ["abb_seamdata", "abb_welddata"])
@pytest.mark.parametrize("value", ["seam1\nMoveAbsJ", "seam1;", "1seam", "seam 1", "",
                                   "MODULE", "endproc", "s" * 33, "se\u00e4m"])
def test_weld_data_names_are_rapid_names(client, field, value):
    base = client.get("/api/cell").json()["setup"]
    r = client.put("/api/cell", json={**base, "weld": {**base["weld"], field: value}})
    assert r.status_code == 422, value
    assert field in str(r.json()["detail"][0]["loc"])
    ok = client.put("/api/cell", json={**base, "weld": {**base["weld"], field: "Seam_7"}})
    assert ok.status_code == 200


def test_the_core_refuses_what_rest_refuses():
    from core.export import ExportError, WeldEquipment

    with pytest.raises(ExportError, match="weld.abb_welddata"):
        WeldEquipment(abb_welddata="w1\nMoveL p0")


#: the canonical calls that are text, not motion or machine state (what a comment becomes)
TEXT_CALLS = {"COMMENT", "MESSAGE"}


@pytest.mark.parametrize("fmt", ["gcode", "gcode5"])
def test_hostile_text_in_gcode_commands_nothing_in_linuxcnc(client, fmt, tmp_path):
    """The G-code programs with every hostile text, run through LinuxCNC's interpreter
    (not the tests' own reader, which skips comment lines): no interpreter error, and the
    same canonical calls — every move, feed, mode, spindle and coolant — as the program
    with harmless text; the text is only ever a COMMENT."""
    from tests.support.rs274 import run_rs274

    pid = _path(client)
    base = client.get("/api/cell").json()["setup"]

    def calls(text: str) -> list[tuple[str, str]]:
        assert client.put("/api/cell", json={**base, "controllers": {fmt: text}}
                          ).status_code == 200
        assert client.patch(f"/api/paths/{pid}", json={"notes": text}).status_code == 200
        r = client.get(f"/api/paths/{pid}/export", params={"format": fmt, "name": text})
        assert r.status_code == 200, r.text
        return run_rs274(r.content, tmp_path)

    harmless = calls("controller seven")
    assert any(name == "COMMENT" and "controller seven" in args for name, args in harmless)
    machine = [c for c in harmless if c[0] not in TEXT_CALLS]
    for text in HOSTILE:
        got = calls(text)
        assert [c for c in got if c[0] not in TEXT_CALLS] == machine, text
        assert sum(c[0] == "COMMENT" for c in got) == sum(c[0] == "COMMENT" for c in harmless)
