"""Accuracy of the vision core, improved vs the paper's algorithms, on simulated runs.

For every built-in workpiece (the basic ones and the hard ones) × several seeds (default
noise, scratches, tack welds, exact calibration): 2D groove error of the *measured*
points (px, distance to the true seam_px; bridged points are flagged, not measurements),
of all points, the frames with a measured point over 1.5 px off, the error of the seam's
end where it lies inside the image (px), 3D position error (mm, distance to the true
seam), normal error (°), gap width error (mm) and, where the plates have a high-low step,
the step height error (mm). Paper mode: the
published groove detector, and the Gaussian-weighted plane fit on the next laser frame
without motion compensation. Writes every figure to ``bench/results/accuracy.json``
(atomically) and prints the table; ``bench/readme_accuracy.py`` writes the docs'
accuracy paragraph from that file.

    python bench/accuracy.py [--workpieces flat,saddle] [--seeds 20,21,22] [--jobs 2]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
from pathlib import Path

import numpy as np
from _provenance import provenance

from core.formats.atomic import atomic_write_text
from core.sim.scoring import score_open_loop
from core.sim.workpieces import WORKPIECES

NAN = float("nan")


def _rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(a**2))) if a.size else NAN


def _max(a: np.ndarray) -> float:
    return float(a.max()) if a.size else NAN


def evaluate(name: str, seed: int) -> dict[str, dict[str, float]]:
    """The figures of both modes (core.sim.scoring's loop, shared with the tests)."""
    out = {}
    for mode, s in score_open_loop(name, seed).items():
        step = s.step_mm - s.true_step_mm
        out[mode] = {"2d_rms": _rms(s.e2_px), "2d_max": _max(s.e2_px),
                     "2d_all_rms": _rms(s.e2_all_px),
                     "frames_over_1_5px": s.frames_over_1_5px, "invalid": s.invalid,
                     "end_max": _max(s.end_px), "ends": len(s.end_px),
                     "3d_rms": _rms(s.e3_mm), "3d_max": _max(s.e3_mm),
                     "n_rms": _rms(s.normal_deg), "n_max": _max(s.normal_deg),
                     "w_p95": float(np.percentile(np.abs(s.width_error_mm), 95))
                     if s.width_error_mm.size else NAN,
                     "step_rms": _rms(step) if s.true_step_mm else NAN}
    return out


RESULTS = Path(__file__).with_name("results") / "accuracy.json"
#: the targets the tests hold the improved detector to on every workpiece (tests/core/
#: test_groove.py): groove RMS and worst over the measured points (px), no frame with a
#: measured point over 1.5 px, the 3D RMS and worst (mm)
TARGETS = {"2d_rms": 0.15, "2d_max": 1.0, "frames_over_1_5px": 0, "3d_rms": 0.005,
           "3d_max": 0.015}


def misses(row: dict) -> list[str]:
    """The targets an improved row misses (none for the paper's rows: it is the baseline)."""
    if row["mode"] != "improved":
        return []
    return [f"{k} {row[k]:.4g} > {v:g}" for k, v in TARGETS.items() if row[k] > v]


def _job(args: tuple[str, int]) -> tuple[str, int, dict[str, dict[str, float]]]:
    name, seed = args
    return name, seed, evaluate(name, seed)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workpieces", default=",".join(WORKPIECES))
    ap.add_argument("--seeds", default="20,21,22",
                    help="held out: the parameters were tuned on seeds 0–2, the chain's "
                         "joins fixed on frames of seeds 4, 5 and 14, the tests use others")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args()
    jobs = [(name, int(seed)) for name in args.workpieces.split(",")
            for seed in args.seeds.split(",")]
    with multiprocessing.get_context("spawn").Pool(max(1, args.jobs)) as pool:
        results = pool.map(_job, jobs)
    rows = [{"workpiece": name, "seed": seed, "mode": mode, **figures}
            for name, seed, out in results for mode, figures in out.items()]
    atomic_write_text(args.out, json.dumps({"format": "seamteach-bench-accuracy/1",
                                            "seeds": sorted({s for _, s in jobs}),
                                            "rows": rows, "provenance": provenance()},
                                           indent=1) + "\n")
    head = (f"{'workpiece':<10} {'seed':>4} {'mode':<9} {'2D rms px':>9} {'2D max':>7} "
            f"{'>1.5':>4} {'end px':>6} {'3D rms mm':>10} {'3D max':>7} {'n rms °':>8} "
            f"{'n max °':>8} {'width p95':>9} {'step rms':>8}")
    print(head)
    for r in rows:
        print(f"{r['workpiece']:<10} {r['seed']:>4} {r['mode']:<9} {r['2d_rms']:>9.3f} "
              f"{r['2d_max']:>7.2f} {r['frames_over_1_5px']:>4} {r['end_max']:>6.2f} "
              f"{r['3d_rms']:>10.4f} {r['3d_max']:>7.4f} {r['n_rms']:>8.3f} "
              f"{r['n_max']:>8.3f} {r['w_p95']:>9.4f} {r['step_rms']:>8.4f}")
    print(f"wrote {args.out}")
    missed = [(r, m) for r in rows if (m := misses(r))]
    for r, m in missed:  # reported, never hidden: the run fails
        print(f"MISSED: {r['workpiece']} seed {r['seed']}: {', '.join(m)}")
    if missed:
        raise SystemExit(f"{len(missed)} row(s) miss the tests' targets")


if __name__ == "__main__":
    main()
