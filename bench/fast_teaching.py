"""Faster teaching: the twin rendered offline at 100 frames/s, taught closed loop at
6000 mm/min, against the paper's 30 frames/s and 2300 mm/min in the same run — the
taught path against the truth, on the S-curve and the hard surfaces, held-out seeds.

Writes ``bench/results/fast_teaching.json`` and the README's line.

    python bench/fast_teaching.py [--seeds 20,21,22]
"""

from __future__ import annotations

import argparse

import numpy as np
from _readme import publish

from core.geometry.polyline import polyline_distance
from core.sim.source import SimulatedSource
from core.sim.workpieces import make_workpiece
from core.teach.session import TeachingSession

BEGIN, END = "<!-- fast-teaching:begin -->", "<!-- fast-teaching:end -->"
WORKPIECES = ("s_curve", "scratched", "high_low", "narrowing", "glare")
#: (frames/s, mm/min): the paper's, and the fast one
SPEEDS = {"paper": (30.0, 2300.0), "fast": (100.0, 6000.0)}


def run(name: str, seed: int, fps: float, speed: float) -> dict[str, float]:
    wp = make_workpiece(name, seed=seed)
    st = TeachingSession(SimulatedSource(wp, fps=fps, speed_mm_min=speed, seed=seed)).run()
    assert st.state == "done" and st.path is not None, st.reason
    seam, _ = wp.seam_truth()
    d = polyline_distance(st.path.p, seam)
    return {"rms_mm": float(np.sqrt(np.mean(d**2))), "max_mm": float(d.max()),
            "length_mm": float(st.path_length_mm)}


def paragraph(doc: dict) -> str:
    rows = doc["rows"]

    def worst(speed: str, key: str) -> float:
        return max(r[speed][key] for r in rows)

    return (f"Teaching faster (`bench/fast_teaching.py`: {', '.join(doc['workpieces'])}, "
            f"seeds {', '.join(map(str, doc['seeds']))}, closed loop, rendered offline): at "
            f"100 frames/s and 6000 mm/min the taught path is within "
            f"{worst('fast', 'rms_mm'):.4f} mm RMS of the truth at worst (worst point "
            f"{worst('fast', 'max_mm'):.4f} mm), against {worst('paper', 'rms_mm'):.4f} mm "
            f"({worst('paper', 'max_mm'):.4f} mm) at the paper's 30 frames/s and 2300 mm/min "
            "in the same run.")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="20,21,22")
    ap.add_argument("--no-write", action="store_true", help="print only")
    args = ap.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    rows = []
    for name in WORKPIECES:
        for seed in seeds:
            row = {"workpiece": name, "seed": seed,
                   **{k: run(name, seed, *v) for k, v in SPEEDS.items()}}
            rows.append(row)
            print(f"{name:10s} seed {seed}: " + " | ".join(
                f"{k} rms {row[k]['rms_mm']:.4f} max {row[k]['max_mm']:.4f}" for k in SPEEDS),
                flush=True)
    doc = {"seeds": seeds, "workpieces": list(WORKPIECES), "rows": rows}
    print(paragraph(doc))
    if not args.no_write:
        publish("fast_teaching", doc, paragraph(doc))


if __name__ == "__main__":
    main()
