"""Write the accuracy paragraph of docs/figures.md from ``bench/results/accuracy.json`` (made by
``bench/accuracy.py``): ranges over every workpiece and seed, the worst cases named, and
which figures the improved pipeline wins — generated, never typed.

    python bench/readme_accuracy.py [--check]   # --check: exit 1 if the page is stale
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from _readme import ROOT, holder, read_block, write_block

RESULTS = Path(__file__).with_name("results") / "accuracy.json"
BEGIN, END = "<!-- accuracy:begin -->", "<!-- accuracy:end -->"
FIGURES = {"2d_rms": "groove RMS, measured points (px)",
           "2d_max": "groove worst, measured points (px)",
           "frames_over_1_5px": "frames with a measured point > 1.5 px",
           "3d_rms": "3D RMS (mm)", "3d_max": "3D worst (mm)",
           "n_rms": "normal RMS (°)", "n_max": "normal worst (°)",
           "w_p95": "gap width p95 error (mm)"}


def paragraph(doc: dict) -> str:
    rows = doc["rows"]
    seeds = ", ".join(str(s) for s in doc["seeds"])
    pieces = sorted({r["workpiece"] for r in rows})
    lines = [f"`bench/accuracy.py` over every built-in workpiece ({', '.join(pieces)}) × "
             f"seeds {seeds} (default noise, scratches, tack welds, exact calibration; the "
             "hard workpieces add long dark scratches crossing the seam on a rough speckled "
             "plate, a 0.3 mm high-low step, a gap narrowing to 0.01 mm, saturated glare and "
             "plate edges; bridged points are flagged, not measurements; "
             "figures from `bench/results/accuracy.json`, this paragraph by "
             "`bench/readme_accuracy.py`):", "",
             "| figure | improved: range (worst case) | paper: range (worst case) |",
             "|---|---|---|"]

    def cell(mode: str, key: str) -> str:
        vals = [(r[key], r["workpiece"], r["seed"]) for r in rows if r["mode"] == mode]
        lo, hi = min(v[0] for v in vals), max(vals)
        digits = 4 if key.startswith(("3d", "w_")) else 3 if key.endswith("rms") else \
            0 if key.startswith("frames") else 2
        return f"{lo:.{digits}f}–{hi[0]:.{digits}f} ({hi[1]} seed {hi[2]})"

    for key, title in FIGURES.items():
        lines.append(f"| {title} | {cell('improved', key)} | {cell('paper', key)} |")
    wins = losses = 0
    lost: list[str] = []
    for r in rows:
        if r["mode"] != "improved":
            continue
        paper = next(q for q in rows if q["mode"] == "paper" and q["workpiece"] ==
                     r["workpiece"] and q["seed"] == r["seed"])
        for key in FIGURES:
            if r[key] <= paper[key] or (r[key] != r[key] and paper[key] != paper[key]):
                wins += 1
            else:
                losses += 1
                lost.append(f"{FIGURES[key]} on {r['workpiece']} seed {r['seed']}")
    lines += ["", f"The improved pipeline is better or equal on {wins} of {wins + losses} "
              "figure × workpiece × seed comparisons"
              + (f"; worse on: {'; '.join(lost)}." if lost else ".")]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true")
    args = ap.parse_args()
    body = paragraph(json.loads(RESULTS.read_text()))
    if args.check:
        sys.exit(0 if read_block(BEGIN, END) == body.strip() else 1)
    write_block(BEGIN, END, body)
    print(f"wrote the accuracy paragraph of {holder(BEGIN).relative_to(ROOT)}")


if __name__ == "__main__":
    main()
