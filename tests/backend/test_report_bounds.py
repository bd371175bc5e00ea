"""Every accepted input gives a report, and a report's drawing is bounded: a seam with
thousands of stretches out of window lists the worst and summarises the rest (the CSV and
JSON keep every point and stretch), its figures draw a bounded number of spans and points
that still cover every stretch and every excursion; notes as long as the API accepts
(10 000 characters, with or without spaces) follow the tables in full."""

from __future__ import annotations

import csv
import io
import shutil
import subprocess

import numpy as np
import pytest

from backend.reports._series import (
    MAX_DRAWN_POINTS,
    MAX_LISTED_STRETCHES,
    envelope,
    listed_stretches,
    spans,
    thinned,
)
from backend.schemas.inspection import Stretch
from tests.needs import missing

INLINE = {"thickness_mm": 1.0, "gap_max_mm": 0.05, "step_max_mm": 0.3}


def _comb(blocks: int, *, worst_at: int) -> tuple[dict, list[tuple[float, float]]]:
    """A straight seam, 0.1 mm between points: blocks of 4 points over the gap limit
    (0.09 mm, and 0.3 mm in block ``worst_at``) between 6 points well inside (0.01 mm):
    ``blocks`` stretches out of window. Its document and where each failing block is
    (along-seam mm, first and last point)."""
    width: list[float] = []
    where: list[tuple[float, float]] = []
    for b in range(blocks):
        width += [0.01] * 6
        first = len(width)
        width += [0.3 if b == worst_at else 0.09] * 4
        where.append((first * 0.1, (first + 3) * 0.1))
    width += [0.01] * 6
    pts = [{"p": [0.0, round(i * 0.1, 6), 0.0], "n": [0.0, 0.0, 1.0], "t": i / 30.0,
            "frame": i, "tangent": [0.0, 1.0, 0.0], "width_mm": w, "confidence": 0.95,
            "step_mm": 0.0} for i, w in enumerate(width)]
    return {"format": "seamteach-path/1", "units": "mm", "frame": "workpiece",
            "points": pts}, where


def _save(client, doc: dict, name: str) -> int:
    r = client.post("/api/paths", json={"name": name, "document": doc})
    assert r.status_code == 201, r.text
    return r.json()["id"]


def _pdftotext(pdf: bytes, tmp_path) -> str:
    if not shutil.which("pdftotext"):
        missing("poppler-utils (pdftotext): apt-get install poppler-utils")
    f = tmp_path / "r.pdf"
    f.write_bytes(pdf)
    return " ".join(subprocess.run(["pdftotext", str(f), "-"], check=True,
                                   capture_output=True, text=True).stdout.split())


def test_thousands_of_stretches_are_listed_worst_first_and_summarised(client, tmp_path):
    doc, where = _comb(1500, worst_at=1234)
    pid = _save(client, doc, "comb")
    rep = client.get(f"/api/paths/{pid}/inspection", params=INLINE).json()
    gap = [w for w in rep["stretches"] if w["quantity"] == "gap"]
    assert len(gap) == 1500  # the JSON keeps every stretch
    pdf = client.get(f"/api/paths/{pid}/report", params=INLINE | {"format": "pdf"})
    assert pdf.status_code == 200, pdf.text[:300]
    text = _pdftotext(pdf.content, tmp_path)
    assert (f"1500 stretches out of window: the {MAX_LISTED_STRETCHES} worst are listed, "
            f"{1500 - MAX_LISTED_STRETCHES} more are in the CSV and JSON reports") in text
    worst = max(gap, key=lambda w: w["worst_mm"])  # 0.3 mm: among those listed
    assert abs(worst["worst_mm"] - 0.3) < 1e-6
    a, b = where[1234]
    assert a - 0.1 < worst["from_mm"] < b < worst["to_mm"] < b + 0.1
    assert f"gap {worst['from_mm']:.2f} {worst['to_mm']:.2f} 0.3000" in text
    html = client.get(f"/api/paths/{pid}/report", params=INLINE | {"format": "html"})
    assert html.status_code == 200 and 'id="left-out"' in html.text
    table = html.text.split('id="stretches"')[1].split("</table>")[0]
    assert table.count("<tr><td>gap</td>") == MAX_LISTED_STRETCHES
    rows = list(csv.DictReader(io.StringIO(client.get(
        f"/api/paths/{pid}/report", params=INLINE | {"format": "csv"}).text)))
    assert len(rows) == len(doc["points"])  # the CSV keeps every point
    assert sum(r["state"] == "fail" for r in rows) >= 4 * 1500


@pytest.mark.parametrize("notes", [
    ("fit-up after clamping; " * 435)[:9990] + "END-NOTES",
    "x" * 9990 + "END-NOTES"])  # (no space to break at)
def test_notes_as_long_as_accepted_give_a_report_with_them_in_full(client, tmp_path, notes):
    from tests.backend.inspection_data import seam_document

    pid = _save(client, seam_document(), "long notes")
    assert len(notes) == 9999
    assert client.patch(f"/api/paths/{pid}", json={"notes": notes}).status_code == 200
    for fmt in ("pdf", "html", "csv", "json"):
        r = client.get(f"/api/paths/{pid}/report", params=INLINE | {
            "format": fmt, "operator": "o" * 500})
        assert r.status_code == 200, (fmt, r.text[:300])
    text = _pdftotext(client.get(f"/api/paths/{pid}/report", params=INLINE | {
        "format": "pdf"}).content, tmp_path)
    assert "END-NOTES" in text.replace(" ", "")  # all of it, after the tables


def _stretches(ends: list[tuple[float, float]]) -> list[Stretch]:
    return [Stretch(quantity="gap", from_mm=a, to_mm=b, worst_mm=0.06 + i * 1e-4,
                    limit_mm=0.05) for i, (a, b) in enumerate(ends)]


class _Report:  # what the series read of a report
    def __init__(self, stretches: list[Stretch]) -> None:
        self.stretches = stretches


def test_the_spans_drawn_are_bounded_and_cover_every_stretch():
    rng = np.random.default_rng(3)
    starts = np.cumsum(rng.uniform(0.5, 5.0, 3000))
    ends = [(float(a), float(a + rng.uniform(0.1, 0.4))) for a in starts]
    drawn = spans(_Report(_stretches(ends)), "gap", most=200)  # type: ignore[arg-type]
    assert len(drawn) == 200
    d = np.array(drawn)
    assert np.all(d[1:, 0] > d[:-1, 1])  # disjoint, in order
    for a, b in ends:  # each stretch inside one drawn span
        k = np.searchsorted(d[:, 0], a, side="right") - 1
        assert d[k, 0] <= a and b <= d[k, 1]
    few = spans(_Report(_stretches(ends[:50])), "gap", most=200)  # type: ignore[arg-type]
    assert few == ends[:50]


def test_the_listed_stretches_are_the_worst_in_order_along_the_seam():
    ws = _stretches([(float(i), i + 0.5) for i in range(500)])
    listed, left = listed_stretches(_Report(ws), most=100)  # type: ignore[arg-type]
    assert left == 400 and len(listed) == 100
    assert [w.from_mm for w in listed] == [float(i) for i in range(400, 500)]  # the worst


def test_the_envelope_keeps_every_excursion_and_is_bounded():
    x = np.arange(200_000) * 0.05
    y = np.full(len(x), 0.02)
    y[123_457] = 0.9  # one point out, and a gap of not measured
    y[50_000:50_100] = np.nan
    ex, ey = envelope(x, y)
    assert len(ex) <= MAX_DRAWN_POINTS + 2
    assert np.nanmax(ey) == 0.9 and x[123_457] in ex
    assert np.all(np.diff(ex) >= 0)
    short_x, short_y = envelope(x[:100], y[:100])
    assert np.array_equal(short_x, x[:100]) and np.array_equal(short_y, y[:100])
    assert len(thinned(np.zeros((50_000, 2)))) == MAX_DRAWN_POINTS
