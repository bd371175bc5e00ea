"""A results folder of an archive re-evaluation, and the regression report between two.

Layout (every file written atomically, so an interrupted batch leaves only whole files)::

    RESULTS/paths/<recording>.json   the taught path (seamteach-path/1), per recording
    RESULTS/rows/<recording>.json    its summary row (with the key of what it was made from)
    RESULTS/summary.json, summary.csv  all rows, sorted by recording

A recording whose row carries the same key (settings and recording unchanged) and whose
path file exists is done: a rerun skips it (resumable). Failed rows are tried again.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any

from core.archive.reteach import COLUMNS, Reteached
from core.errors import FormatError
from core.formats.atomic import atomic_write_text
from core.formats.csvcells import csv_cell
from core.formats.pathfile import load_path
from core.teach.compare import compare_paths

SUMMARY_FORMAT = "seamteach-batch/1"


def _name(relative: str) -> str:
    return "_archive" if relative in ("", ".") else relative


class ResultsFolder:
    def __init__(self, root: Path) -> None:
        self.root = root

    def path_file(self, relative: str) -> Path:
        return self.root / "paths" / f"{_name(relative)}.json"

    def row_file(self, relative: str) -> Path:
        return self.root / "rows" / f"{_name(relative)}.json"

    def done(self, relative: str, key: str) -> dict[str, Any] | None:
        """The stored row of ``relative`` if it was taught with ``key`` (else None)."""
        try:
            row = json.loads(self.row_file(relative).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        if not isinstance(row, dict) or row.get("key") != key or row.get("status") != "ok" \
                or not self.path_file(relative).is_file():
            return None
        return row

    def store(self, result: Reteached) -> None:
        """The path file first, then the row that says it is done."""
        relative = result.row["recording"]
        if result.document is not None:
            target = self.path_file(relative)
            target.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(target, result.document)
        self.store_row(result.row)

    def store_row(self, row: dict[str, Any]) -> None:
        target = self.row_file(row["recording"])
        target.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(target, json.dumps(row, indent=1))

    def rows(self) -> list[dict[str, Any]]:
        rows = []
        for f in sorted((self.root / "rows").rglob("*.json")):
            try:
                rows.append(json.loads(f.read_text(encoding="utf-8")))
            except (OSError, ValueError):
                continue  # (written atomically: only a foreign file is broken)
        return sorted(rows, key=lambda r: str(r.get("recording")))

    def write_summary(self, rows: list[dict[str, Any]], settings: dict[str, str]) -> None:
        self.root.mkdir(parents=True, exist_ok=True)
        ok = [r for r in rows if r.get("status") == "ok"]
        doc = {"format": SUMMARY_FORMAT, "settings": settings, "recordings": len(rows),
               "ok": len(ok), "failed": len(rows) - len(ok),
               "frames": sum(int(r.get("frames") or 0) for r in rows), "rows": rows}
        atomic_write_text(self.root / "summary.json", json.dumps(doc, indent=1))
        atomic_write_text(self.root / "summary.csv", to_csv(rows, COLUMNS))


def to_csv(rows: list[dict[str, Any]], columns: tuple[str, ...]) -> str:
    out = io.StringIO()
    w = csv.DictWriter(out, fieldnames=list(columns), extrasaction="ignore",
                       lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: csv_cell(r.get(k)) for k in columns})
    return out.getvalue()


#: the regression report's columns
REGRESSION_COLUMNS = ("recording", "status", "max_mm", "rms_mm", "mean_offset_mm",
                      "points_a", "points_b", "length_a_mm", "length_b_mm")


def regression(a: ResultsFolder, b: ResultsFolder) -> list[dict[str, Any]]:
    """Per recording in either folder: how far run B's path lies from run A's (the
    compare of two paths: max and RMS distance of B's points to A's polyline, mean offset),
    or why it cannot be compared (failed or missing on one side). Worst first: what cannot
    be compared, then by max distance."""
    rows_a = {r["recording"]: r for r in a.rows()}
    rows_b = {r["recording"]: r for r in b.rows()}
    report = []
    for rec in sorted(set(rows_a) | set(rows_b)):
        ra, rb = rows_a.get(rec), rows_b.get(rec)
        row: dict[str, Any] = dict.fromkeys(REGRESSION_COLUMNS)
        row["recording"] = rec
        for side, r in (("a", ra), ("b", rb)):
            if r is not None:
                row[f"points_{side}"], row[f"length_{side}_mm"] = r.get("points"), \
                    r.get("length_mm")
        problem = _side_problem("A", ra) or _side_problem("B", rb)
        if problem:
            row["status"] = problem
        else:
            try:
                pa, pb = load_path(a.path_file(rec)), load_path(b.path_file(rec))
                c = compare_paths(pa.p, pb.p)
            except (FormatError, ValueError, OSError) as exc:
                row["status"] = f"cannot compare: {exc}"
            else:
                row.update(status="compared", max_mm=round(c.max_mm, 5),
                           rms_mm=round(c.rms_mm, 5),
                           mean_offset_mm=[round(float(v), 5) for v in c.mean_offset_mm])
        report.append(row)

    def worst(r: dict[str, Any]) -> tuple[int, float]:
        if r["status"] != "compared":
            return (0, 0.0)
        return (1, -float(r["max_mm"]) if math.isfinite(r["max_mm"]) else 0.0)

    return sorted(report, key=worst)


def _side_problem(side: str, row: dict[str, Any] | None) -> str:
    if row is None:
        return f"only in {'B' if side == 'A' else 'A'}"
    if row.get("status") != "ok":
        return f"failed in {side}: {row.get('reason')}"
    return ""


def regression_csv(rows: list[dict[str, Any]]) -> str:
    flat = [{**r, "mean_offset_mm": " ".join(map(str, r["mean_offset_mm"]))
             if isinstance(r.get("mean_offset_mm"), list) else r.get("mean_offset_mm")}
            for r in rows]
    return to_csv(flat, REGRESSION_COLUMNS)


def reteach_into(results: str, archive: str, relative: str, overrides: dict[str, str],
                 decode_threads: int = 2) -> dict[str, Any]:
    """One batch task: re-teach ``archive/relative`` and store its path and row under
    ``results`` (on the machine that decodes the frames; only the row travels back);
    ``decode_threads`` as :func:`core.archive.reteach.reteach` takes it."""
    from core.archive.reteach import reteach

    result = reteach(Path(archive), relative, overrides, decode_threads=decode_threads)
    ResultsFolder(Path(results)).store(result)
    return result.row


def prepare_worker() -> None:
    """Ready a batch worker process: one OpenCV thread (the cluster has a process per
    core), the pipeline imported and its kernels loaded."""
    import cv2

    from core.vision.warm import warm_kernels

    cv2.setNumThreads(1)
    warm_kernels()
