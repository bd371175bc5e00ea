"""Accuracy that backs the verdict: the taught path's gap width and high-low step against
the twin's truth, and the verdict's stretches against the truth's, on held-out seeds.

Closed-loop teaching (the console's default settings) of two hard workpieces, seeds
20–22 (nobody tuned on them):

- the closing gap (``narrowing`` with its widest gap 0.08 mm, closing to 0.01 mm twice):
  gap width error where measured (RMS, worst), the false step on this level joint
  (median and p95 of |step|), and the out-of-window stretches against a 0.05 mm gap limit;
- the high-low step (``high_low``, 0.3 mm): step error (RMS) and the stretches against
  ISO 5817 B at t = 1 mm (h ≤ 0.3 mm).

The truth's stretches: the same verdict (``core.inspect.inspect_seam``, the same σ and
risk) on the true values at the taught points (the twin's gap at each point's part-frame
y; the step where the point lies on the seam), so the comparison measures the measurement,
not the guard band. Stretch ends are compared pairwise (the largest distance of either
end, mm). Baseline in the same run: the per-point raw measurement before the path's
smoothing window (``raw_points``), to show what the path processing adds.

    python bench/inspection.py [--seeds 20,21,22] [--jobs 2]

Writes ``bench/results/inspection.json`` and the README's paragraph from it.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os

import numpy as np
from _readme import publish

from core.geometry import transforms
from core.inspect import JointSpec, Limit, inspect_seam, iso5817_misalignment
from core.inspect.path import arc_length_mm

BEGIN, END = "<!-- inspection:begin -->", "<!-- inspection:end -->"
GAP_LIMIT_MM = 0.05
CASES = {"closing gap": ("narrowing", 0.08), "high-low": ("high_low", 0.06)}


def _rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(a**2))) if a.size else float("nan")


def _stretch_error(measured: list, truth: list) -> tuple[float, int, int]:
    """The largest end distance (mm) between paired stretches, and the two counts."""
    if len(measured) != len(truth):
        return float("inf"), len(measured), len(truth)
    worst = 0.0
    for m, t in zip(measured, truth, strict=True):
        worst = max(worst, abs(m.from_mm - t.from_mm), abs(m.to_mm - t.to_mm))
    return worst, len(measured), len(truth)


def run(case: str, seed: int) -> dict:
    from core.sim.source import SimulatedSource
    from core.sim.workpieces import make_workpiece
    from core.teach.session import TeachingSession

    name, gap = CASES[case]
    wp = make_workpiece(name, seed=seed, gap=gap)
    st = TeachingSession(SimulatedSource(wp, seed=seed)).run()
    path = st.path
    assert path is not None
    p_part = transforms.apply(np.linalg.inv(wp.T_work_part), path.p)
    true_gap = wp.gap_at(p_part[:, 1])
    true_step = np.full(len(path), wp.step)
    measured = np.isfinite(path.width) & (path.confidence >= 0.5)
    out: dict = {"case": case, "seed": seed, "points": len(path),
                 "coverage_pct": round(100.0 * float(measured.mean()), 2)}
    gap_err = path.width[measured] - true_gap[measured]
    out["gap_rms_mm"] = _rms(gap_err)
    out["gap_worst_mm"] = float(np.abs(gap_err).max())
    step_ok = np.isfinite(path.step) & (path.confidence >= 0.5)
    step_err = path.step[step_ok] - true_step[step_ok]
    raw = st.raw_points
    raw_ok = np.isfinite(raw.width) & (raw.confidence >= 0.5)
    raw_part = transforms.apply(np.linalg.inv(wp.T_work_part), raw.p[raw_ok])
    out["raw_gap_rms_mm"] = _rms(raw.width[raw_ok] - wp.gap_at(raw_part[:, 1]))
    raw_step = np.abs(raw.step[np.isfinite(raw.step) & (raw.confidence >= 0.5)])
    s = arc_length_mm(path.p)
    conf = path.confidence
    if case == "closing gap":
        out["false_step_median_mm"] = float(np.median(np.abs(step_err)))
        out["false_step_p95_mm"] = float(np.percentile(np.abs(step_err), 95))
        out["raw_false_step_p95_mm"] = float(np.percentile(np.abs(raw_step), 95))
        spec = JointSpec("gap 0.05", thickness_mm=1.0,
                         limits={"gap": Limit(constant_mm=GAP_LIMIT_MM)})
        v = inspect_seam(s, spec=spec, gap_mm=path.width, confidence=conf)
        t = inspect_seam(s, spec=spec, gap_mm=np.where(measured, true_gap, np.nan),
                         confidence=conf)
    else:
        out["step_rms_mm"] = _rms(step_err)
        out["step_median_mm"] = float(np.median(path.step[step_ok]))
        out["raw_step_rms_mm"] = _rms(raw_step - wp.step)
        spec = iso5817_misalignment(1.0, "B")
        v = inspect_seam(s, spec=spec, step_mm=path.step, confidence=conf)
        t = inspect_seam(s, spec=spec, step_mm=np.where(step_ok, true_step, np.nan),
                         confidence=conf)
    err, nm, nt = _stretch_error(list(v.stretches), list(t.stretches))
    out.update(stretch_end_mm=err, stretches=nm, true_stretches=nt,
               verdict="go" if v.go else "no-go", true_verdict="go" if t.go else "no-go")
    return out


def paragraph(doc: dict) -> str:
    rows = doc["rows"]

    def of(case: str, key: str) -> np.ndarray:
        return np.array([r[key] for r in rows if r["case"] == case and key in r], float)

    both = np.concatenate([of(c, "gap_rms_mm") for c in CASES])
    gap_rms = float(np.sqrt(np.mean(both**2)))
    gap_worst = max(float(of(c, "gap_worst_mm").max()) for c in CASES)
    raw_gap = float(np.sqrt(np.mean(np.concatenate([of(c, "raw_gap_rms_mm")
                                                    for c in CASES]) ** 2)))
    per_case = {c: float(np.sqrt(np.mean(of(c, "gap_rms_mm") ** 2))) for c in CASES}
    step_rms = float(np.sqrt(np.mean(of("high-low", "step_rms_mm") ** 2)))
    raw_step = float(np.sqrt(np.mean(of("high-low", "raw_step_rms_mm") ** 2)))
    false_med = float(np.median(of("closing gap", "false_step_median_mm")))
    false_p95 = float(of("closing gap", "false_step_p95_mm").max())
    ends = {c: float(of(c, "stretch_end_mm").max()) for c in CASES}
    agree = all(r["verdict"] == r["true_verdict"] for r in rows)
    seeds = ", ".join(str(s) for s in doc["seeds"])
    return (
        f"On held-out seeds {seeds} of the twin (closed-loop teaching, default settings), "
        f"the taught path's gap width is within {gap_rms:.4f} mm RMS of the truth where "
        f"measured (worst {gap_worst:.4f} mm; the raw per-frame widths {raw_gap:.4f} mm "
        f"RMS) — {per_case['closing gap']:.4f} mm on the closing gap (0.08 → 0.01 mm), "
        f"{per_case['high-low']:.4f} mm across the high-low step, each end of the width "
        f"taken on its own plate —; the "
        f"high-low step of 0.3 mm is measured within {step_rms:.4f} mm RMS (raw "
        f"{raw_step:.4f} mm); on the level closing-gap joint the false step is "
        f"{false_med:.4f} mm median, {false_p95:.4f} mm at the worst seed's p95. The "
        f"verdict's out-of-window stretches end within {ends['closing gap']:.2f} mm of the "
        f"truth's on the closing gap against a {GAP_LIMIT_MM} mm gap limit and within "
        f"{ends['high-low']:.2f} mm on the high-low part against ISO 5817 B at t = 1 mm; "
        f"the verdict {'agrees with' if agree else 'differs from'} the truth's on every "
        f"run. (`bench/inspection.py`, {len(rows)} runs.)")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", default="20,21,22")
    ap.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1))
    args = ap.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    tasks = [(c, s) for c in CASES for s in seeds]
    with multiprocessing.get_context("spawn").Pool(args.jobs) as pool:
        rows = pool.starmap(run, tasks)
    for r in rows:
        print({k: (round(v, 5) if isinstance(v, float) else v) for k, v in r.items()})
    doc = {"format": "seamteach-bench/1", "seeds": seeds, "gap_limit_mm": GAP_LIMIT_MM,
           "rows": rows}
    text = paragraph(doc)
    print(text)
    publish("inspection", doc, text)


if __name__ == "__main__":
    main()
