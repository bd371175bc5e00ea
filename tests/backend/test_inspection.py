"""Joint inspection over REST: stored and versioned specifications, the specification
chosen per part, the verdict of a path with known gap and step profiles (the stretches'
ends computed here from the profiles), the report files (PDF read back by poppler's
pdftotext and rendered by pdftoppm, CSV parsed, HTML checked for no external
reference), the SPC charts across parts; bad requests name the field."""

from __future__ import annotations

import csv
import io
import shutil
import subprocess

import numpy as np
import pytest
from fastapi.testclient import TestClient
from scipy.stats import norm

from backend.app import create_app
from tests.backend.conftest import make_settings
from tests.backend.inspection_data import closing_gap, seam_document
from tests.needs import missing

Z95 = norm.ppf(0.95)
SIGMA_GAP = 0.005  # the default 1σ of the gap width (core.inspect.Uncertainty)
INLINE = {"thickness_mm": 1.0, "gap_max_mm": 0.05, "step_max_mm": 0.3}


def _save(client, doc: dict, name: str, seam: str | None = None) -> int:
    body = {"name": name, "document": doc} | ({"seam": seam} if seam else {})
    r = client.post("/api/paths", json=body)
    assert r.status_code == 201, r.text
    return r.json()["id"]


def _gap_fail_start() -> float:
    """Where P(gap > 0.05) passes 5 % on the closing gap (the profile inverted here)."""
    g = 0.05 - Z95 * SIGMA_GAP
    return 40.0 + 30.0 * (g - 0.02) / 0.06


def test_a_path_is_judged_where_its_profiles_say(client):
    pid = _save(client, seam_document(), "door left")
    r = client.get(f"/api/paths/{pid}/inspection", params=INLINE)
    assert r.status_code == 200, r.text
    rep = r.json()
    assert rep["verdict"] == "no-go" and not rep["go"]
    got = [(w["quantity"], w["from_mm"], w["to_mm"]) for w in rep["stretches"]]
    # step 0.4 > 0.3 on 20–35 mm: each end where the value interpolated between the 0.5 mm
    # points reaches 0.3 − z·σ; the gap from where its 95 % bound crosses 0.05 (on the
    # linear ramp: exact) to the bridged stretch (halfway), and after it to the end
    f = (0.3 - Z95 * 0.015) / 0.4
    assert got[0][0] == "step"
    assert got[0][1] == pytest.approx(19.5 + 0.5 * f, abs=1e-3)
    assert got[0][2] == pytest.approx(35.5 - 0.5 * f, abs=1e-3)
    assert got[1][0] == "gap" and got[1][1] == pytest.approx(_gap_fail_start(), abs=2e-3)
    assert got[1][2] == 79.75 and got[2] == ("gap", 84.25, 100.0)
    pts = rep["points"]
    s = np.array(pts["s_mm"])
    bridged = (s >= 80.0) & (s <= 84.0)
    assert all(pts["state"][i] == "not measured" for i in np.flatnonzero(bridged))
    assert rep["coverage_pct"] == pytest.approx(100 * (1 - bridged.mean()), abs=1e-3)
    k = int(np.searchsorted(s, 50.0))  # P(exceed) as the normal law gives it
    assert pts["p_exceed"]["gap"][k] == pytest.approx(
        1 - norm.cdf((0.05 - closing_gap(s[k])) / SIGMA_GAP), abs=1e-4)
    assert rep["stats"]["gap"]["max_mm"] == pytest.approx(0.08)
    tr = rep["traceability"]
    assert tr["path_name"] == "door left" and tr["seam"] == "door left"
    assert tr["calibration_version"].startswith("cal-7") and tr["seamteach_version"]
    assert tr["spec_id"] is None and "user is responsible" in rep["disclaimer"]


def test_specifications_are_stored_versioned_and_chosen_per_part(client):
    body = {"name": "door 1 mm", "thickness_mm": 1.0, "process": "laser",
            "limits": {"gap": {"constant_mm": 0.05}, "step": {"coefficient": 0.3}}}
    r = client.post("/api/specs", json=body)
    assert r.status_code == 201, r.text
    v1 = r.json()
    assert v1["version"] == 1 and v1["limits_mm"] == {"gap": 0.05, "step": 0.3}
    assert client.post("/api/specs", json=body).status_code == 409
    body["limits"]["gap"] = {"constant_mm": 0.09}
    v2 = client.put(f"/api/specs/{v1['id']}", json=body).json()
    assert v2["version"] == 2 and v2["name"] == "door 1 mm" and v2["id"] != v1["id"]
    assert [v["version"] for v in client.get(f"/api/specs/{v1['id']}/versions").json()] \
        == [2, 1]
    assert [s["id"] for s in client.get("/api/specs").json()] == [v2["id"]]
    renamed = body | {"name": "other"}
    assert client.put(f"/api/specs/{v1['id']}", json=renamed).status_code == 422

    pid = _save(client, seam_document(bridged=None), "part A")
    r = client.get(f"/api/paths/{pid}/inspection")
    assert r.status_code == 422 and "spec" in r.json()["detail"]
    # version 1 (gap ≤ 0.05) fails the gap; version 2 (≤ 0.09) does not
    old = client.get(f"/api/paths/{pid}/inspection", params={"spec": v1["id"]}).json()
    assert {w["quantity"] for w in old["stretches"]} == {"gap", "step"}
    assert old["traceability"]["spec_version"] == 1
    assert client.put(f"/api/paths/{pid}/spec", json={"spec": v2["id"]}).status_code == 200
    assert client.get(f"/api/paths/{pid}").json()["spec_id"] == v2["id"]
    new = client.get(f"/api/paths/{pid}/inspection").json()
    assert {w["quantity"] for w in new["stretches"]} == {"step"}
    assert new["traceability"]["spec_id"] == v2["id"]
    assert client.put(f"/api/paths/{pid}/spec", json={"spec": 999}).status_code == 404


@pytest.mark.parametrize(("body", "field"), [
    ({"thickness_mm": 1e-300, "limits": {"gap": {"coefficient": 0.1}}}, "thickness_mm"),
    ({"thickness_mm": 1.0, "limits": {"gap": {"coefficient": 0.1, "cap_mm": 1e-300}}},
     "limits.gap"),
    ({"thickness_mm": 0.05, "limits": {"step": {"coefficient": 1e-3}}}, "limits.step"),
])
def test_a_spec_with_no_limit_in_effect_is_refused(client, body, field):
    r = client.post("/api/specs", json={"name": "tiny", **body})
    assert r.status_code == 422 and field in r.text, r.text
    assert all(s["name"] != "tiny" for s in client.get("/api/specs").json())


def test_presets_are_the_standards_numbers(client):
    r = client.get("/api/specs/presets", params={"thickness_mm": 1.0,
                                                 "spot_diameter_mm": 0.6})
    by_name = {s["name"]: s for s in r.json()}
    b = by_name["ISO 5817 B linear misalignment"]["limits"]["step"]
    assert (b["coefficient"], b["constant_mm"]) == (0.1, 0.2)  # 0.2 + 0.1 t
    assert "rule of thumb" in by_name["ISO 5817 D linear misalignment"]["source"]
    laser = by_name["laser butt-weld window"]["limits"]
    assert laser["gap"]["cap_mm"] == pytest.approx(0.18) and laser["offset"]["constant_mm"] == 0.3


@pytest.mark.parametrize(("params", "field"), [
    ({"thickness_mm": 1.0, "gap_max_mm": -1}, "gap_max_mm"),
    ({"gap_max_mm": 0.05}, "thickness_mm"),
    ({"preset": "laser", "thickness_mm": 1.0}, "spot_diameter_mm"),
    ({"preset": "iso5817", "thickness_mm": 0.2}, "thickness_mm"),
    ({"spec": 1, "preset": "iso5817", "thickness_mm": 1.0}, "spec"),
    ({"risk": 0.7, "thickness_mm": 1.0, "gap_max_mm": 0.05}, "risk"),
    ({"format": "docx", "thickness_mm": 1.0, "gap_max_mm": 0.05}, "format"),
])
def test_bad_inspection_requests_name_the_field(client, params, field):
    pid = _save(client, seam_document(), "bad")
    url = f"/api/paths/{pid}/report" if "format" in params else f"/api/paths/{pid}/inspection"
    r = client.get(url, params=params)
    assert r.status_code == 422, r.text
    assert field in r.text


def test_bad_specifications_name_the_field(client):
    base = {"name": "x", "thickness_mm": 1.0, "limits": {"gap": {"constant_mm": 0.05}}}
    for bad, field in [({"thickness_mm": 0}, "thickness_mm"), ({"limits": {}}, "limits"),
                       ({"limits": {"width": {"constant_mm": 1}}}, "width"),
                       ({"limits": {"gap": {"cap_mm": -1}}}, "cap_mm"),
                       ({"limits": {"gap": {}}}, "limit of 0 mm")]:
        r = client.post("/api/specs", json=base | bad)
        assert r.status_code == 422 and field in r.text, (bad, r.text)
    assert client.get("/api/specs/5").status_code == 404


def test_writing_specifications_needs_the_token(tmp_path):
    with TestClient(create_app(make_settings(tmp_path, api_token="s3cret"))) as c:
        body = {"name": "x", "thickness_mm": 1.0, "limits": {"gap": {"constant_mm": 0.05}}}
        assert c.post("/api/specs", json=body).status_code == 401
        assert c.put("/api/specs/1", json=body).status_code == 401
        assert c.put("/api/paths/1/spec", json={"spec": None}).status_code == 401
        auth = {"Authorization": "Bearer s3cret"}
        assert c.post("/api/specs", json=body, headers=auth).status_code == 201


def _pdftotext(pdf: bytes, tmp_path) -> str:
    f = tmp_path / "r.pdf"
    f.write_bytes(pdf)
    return subprocess.run(["pdftotext", "-layout", str(f), "-"], check=True,
                          capture_output=True, text=True).stdout


def test_the_pdf_report_reads_back_with_the_verdict_stretches_and_traceability(client,
                                                                               tmp_path):
    if not (shutil.which("pdftotext") and shutil.which("pdftoppm")):
        missing("poppler-utils (pdftotext, pdftoppm): apt-get install poppler-utils")
    pid = _save(client, seam_document(), "door <left> & co")
    client.patch(f"/api/paths/{pid}", json={"notes": "fit-up after clamping"})
    r = client.get(f"/api/paths/{pid}/report", params=INLINE | {
        "format": "pdf", "operator": "A. Smith <b>shift 2</b>"})
    assert r.status_code == 200 and r.headers["content-type"] == "application/pdf"
    assert 'filename="door__left____co-inspection.pdf"' in r.headers["content-disposition"]
    rep = client.get(f"/api/paths/{pid}/inspection", params=INLINE).json()
    text = _pdftotext(r.content, tmp_path)
    flat = " ".join(text.split())
    assert "NO-GO" in flat and "door <left> & co" in flat  # escaped, not markup
    assert "A. Smith <b>shift 2</b>" in flat and "fit-up after clamping" in flat
    for w in rep["stretches"]:  # every failed stretch, as the JSON gives it
        assert f"{w['quantity']} {w['from_mm']:.2f} {w['to_mm']:.2f}" in flat, w
    tr = rep["traceability"]
    for value in (tr["seamteach_version"], tr["calibration_version"], "user is responsible"):
        assert value in flat
    pages = tmp_path / "page"
    subprocess.run(["pdftoppm", "-r", "40", "-png", str(tmp_path / "r.pdf"), str(pages)],
                   check=True)
    import cv2
    rendered = sorted(tmp_path.glob("page*.png"))
    assert rendered
    img = cv2.imread(str(rendered[-1]))  # the figures' page: drawn, in colour
    assert img is not None and img.std() > 10
    red = (img[..., 2] > 180) & (img[..., 1] < 90) & (img[..., 0] < 90)
    assert red.sum() > 20  # the failed stretches and points drawn red


def test_the_csv_report_has_a_row_per_point_with_traceability(client):
    doc = seam_document()
    pid = _save(client, doc, "=HYPERLINK(\"x\")")
    r = client.get(f"/api/paths/{pid}/report", params=INLINE | {
        "format": "csv", "operator": "+cmd|' /C calc'!A0"})
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    rows = list(csv.DictReader(io.StringIO(r.text)))
    assert len(rows) == len(doc["points"])
    assert rows[0]["part"].startswith("'=") and rows[0]["operator"].startswith("'+")
    for row, p in zip(rows, doc["points"], strict=True):
        assert float(row["y_mm"]) == p["p"][1]
        if p["width_mm"] is None:
            assert row["gap_mm"] == "" and row["state"] == "not measured"
        else:
            assert float(row["gap_mm"]) == pytest.approx(p["width_mm"], abs=1e-5)
    assert {r["seam_verdict"] for r in rows} == {"no-go"}
    assert rows[0]["calibration_version"].startswith("cal-7") and rows[0]["limit_gap_mm"]


def test_the_html_report_is_one_file_that_fetches_nothing(client):
    pid = _save(client, seam_document(), "door <script>alert(1)</script>")
    r = client.get(f"/api/paths/{pid}/report", params=INLINE | {"format": "html"})
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    html = r.text
    assert "<script>alert(1)</script>" not in html and "&lt;script&gt;alert(1)" in html
    assert "default-src 'none'" in html  # the CSP forbids every fetch
    import re
    # outside plotly's own script (its code carries link strings; the browser test shows
    # that nothing is fetched), no element points anywhere
    head, _, rest = html.partition("<script>")
    page = head + rest.partition("</script>")[2]
    assert not re.search(r"""(src|href)\s*=""", page)
    assert page.count("<script") == 1  # the figures' own


def test_spc_charts_the_parts_of_a_seam(client):
    """Five parts of one seam, their gaps offset by known amounts: the I chart's values
    are each part's median gap, Cpk (USL − x̄)/(3·MR̄/1.128) computed here."""
    offsets = [0.0, 0.004, -0.002, 0.006, 0.001]
    ids = [_save(client, seam_document(bridged=None, gap_offset_mm=o), f"door {k}",
                 seam="door") for k, o in enumerate(offsets)]
    _save(client, seam_document(bridged=None), "other part")  # another seam: not charted
    r = client.get(f"/api/paths/{ids[2]}/spc", params=INLINE)
    assert r.status_code == 200, r.text
    spc = r.json()
    assert [p["path_id"] for p in spc["parts"]] == ids and spc["parts_left_out"] == 0
    s = np.arange(0.0, 100.0 + 1e-9, 0.5)
    med = np.array([np.median(closing_gap(s) + o) for o in offsets])
    gap = next(c for c in spc["charts"] if c["quantity"] == "gap")
    assert np.allclose(gap["values_mm"], med, atol=1e-5)
    sigma = np.mean(np.abs(np.diff(med))) / 1.128
    assert gap["cpk"] == pytest.approx((0.05 - med.mean()) / (3 * sigma), abs=2e-3)
    html = client.get(f"/api/paths/{ids[0]}/report", params=INLINE | {"format": "html"}).text
    assert 'id="spc-gap"' in html and "Across parts of seam" in html
