"""Every CSV the project writes quotes text a spreadsheet would run as a formula; numbers
stay numbers."""

from __future__ import annotations

import csv
import io

import pytest

from core.archive.results import ResultsFolder, regression_csv
from core.archive.reteach import COLUMNS
from core.formats.csvcells import csv_cell

HOSTILE = "=2+5+cmd|' -C calc'!A0"


@pytest.mark.parametrize("text", [HOSTILE, "+1+1", "-2+3", "@SUM(A1)", "\tx", "\rx",
                                  "\uff1d1+1", "-cmd|' /C calc'!A0"])
def test_a_formula_is_quoted(text):
    assert csv_cell(text) == "'" + text


@pytest.mark.parametrize("value", [-0.12, 3, "-0.12", "-1e-3", "-0.1 0.2 0.3", "cell-a/x",
                                   "ok"])
def test_data_is_left_as_it_is(value):
    assert csv_cell(value) == value
    assert csv_cell(None) == ""


def _rows(text: str) -> list[dict[str, str]]:
    return list(csv.DictReader(io.StringIO(text)))


def test_the_batch_summary_and_the_regression_report_quote_a_hostile_folder(tmp_path):
    row = {"recording": f"cell-a/{HOSTILE}", "status": "failed", "reason": "@calc",
           "frames": 3, "length_mm": -0.0, "gap_min_mm": -0.25}
    folder = ResultsFolder(tmp_path)
    folder.write_summary([row, {**row, "recording": HOSTILE}], {})
    summary = _rows((tmp_path / "summary.csv").read_text())
    assert {r["recording"] for r in summary} == {f"cell-a/{HOSTILE}", "'" + HOSTILE}
    assert all(r["reason"] == "'@calc" and r["gap_min_mm"] == "-0.25" for r in summary)
    assert set(COLUMNS) <= set(summary[0])
    regression = _rows(regression_csv([{"recording": HOSTILE, "status": "=1",
                                        "mean_offset_mm": [-0.1, 0.2, 0.3]}]))
    assert regression[0]["recording"] == "'" + HOSTILE and regression[0]["status"] == "'=1"
    assert regression[0]["mean_offset_mm"] == "-0.1 0.2 0.3"
