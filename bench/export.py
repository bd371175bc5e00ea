"""Robot program targets: how far the controller's motion leaves the taught seam.

For every built-in workpiece (its true seam, taught at 1 mm) and three synthetic seams (a
sharp 90° corner, a 1000-point helix, a plate whose normal twists ±5° about a straight
seam), the targets of ``core.export.motion.plan_motion`` against the baseline the exporter
used before (points dropped by position alone within 0.05 mm, tangents by central
differences, a fixed 1 mm blend at every inner target): the controller's motion
(linear position, slerp orientation; in a blend zone the straight cut between its entry
and exit, the farthest any blend inside the corner can go) is sampled every 0.05 mm and
compared with the dense true seam and its torch frames (z = −n, x = the tangent on the
surface, 10° push). Prints targets, worst position (mm) and orientation (°) error, the
median planning time of 5 runs and its ratio to the baseline's, per seam.

    python bench/export.py

Writes ``bench/results/export.json`` and the docs' table from it.
"""

from __future__ import annotations

import time

import numpy as np
from _readme import publish
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation, Slerp

from core.export.motion import plan_motion
from core.export.poses import torch_frames
from core.sim.workpieces import WORKPIECES, make_workpiece

TRAVEL_DEG = 10.0
BEGIN, END = "<!-- export:begin -->", "<!-- export:end -->"
HEADER = (f"{'seam':14s} {'pts':>5s} | {'baseline: targets':>17s} {'pos mm':>8s} "
          f"{'ori °':>7s} {'ms':>6s} | {'planned: targets':>16s} {'pos mm':>8s} {'ori °':>7s} "
          f"{'ms':>6s} {'time ×':>6s}")


def line(r: dict) -> str:
    """One seam's row of the table."""
    b, m = r["baseline"], r["planned"]
    return (f"{r['seam']:14s} {r['points']:5d} | {b['targets']:17d} {b['pos_mm']:8.4f} "
            f"{b['ori_deg']:7.3f} {b['ms']:6.1f} | {m['targets']:16d} {m['pos_mm']:8.4f} "
            f"{m['ori_deg']:7.3f} {m['ms']:6.1f} {m['ms'] / b['ms']:6.1f}")


def table(doc: dict) -> str:
    """The docs' table (a fenced block), from the results."""
    return "\n".join(["```", HEADER, *(line(r) for r in doc["rows"]), "```"])


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def frames_of(p: np.ndarray, t: np.ndarray, n: np.ndarray) -> Rotation:
    x = _unit(t - np.einsum("ij,ij->i", t, n)[:, None] * n)
    M = np.stack([x, np.cross(-n, x), -n], axis=2)
    return Rotation.from_matrix(M) * Rotation.from_euler("y", TRAVEL_DEG, degrees=True)


def seams() -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """name → (dense points K×3, dense unit tangents, dense unit normals)."""
    out = {}
    for name in WORKPIECES:
        p, n = make_workpiece(name).seam_truth(spacing=0.01)
        out[name] = (p, _unit(np.gradient(p, axis=0)), n)
    s = np.linspace(0, 50, 5001)
    z = np.zeros_like(s)
    out["L corner 90°"] = (np.vstack([np.column_stack([z, s, z]),
                                      np.column_stack([s, z + 50, z])]),
                           np.vstack([np.tile([0.0, 1, 0], (len(s), 1)),
                                      np.tile([1.0, 0, 0], (len(s), 1))]),
                           np.tile([0.0, 0, 1], (2 * len(s), 1)))
    u = np.linspace(0, 4 * np.pi, 40001)
    r, h = 20.0, 10 / (2 * np.pi)
    out["helix"] = (np.column_stack([r * np.cos(u), r * np.sin(u), h * u]),
                    _unit(np.column_stack([-r * np.sin(u), r * np.cos(u), h + 0 * u])),
                    np.column_stack([np.cos(u), np.sin(u), 0 * u]))
    y = np.linspace(0, 100, 10001)
    out["twist ±5°"] = (np.column_stack([0 * y, y, 0 * y]), np.tile([0.0, 1, 0], (len(y), 1)),
                        Rotation.from_euler("y", 5 * np.sin(2 * np.pi * y / 50)[:, None],
                                            degrees=True).apply([0.0, 0, 1]))
    return out


def taught(p: np.ndarray, n: np.ndarray, spacing: float = 1.0, count: int | None = None
           ) -> tuple[np.ndarray, np.ndarray]:
    """The seam as a taught path: points every ``spacing`` mm of arc (or ``count``), and
    its corners (the path processing keeps them sharp), without points 0.3 mm around."""
    s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    k = np.searchsorted(s, np.linspace(0, s[-1], count or int(s[-1] / spacing) + 1))
    k = np.unique(np.clip(k, 0, len(p) - 1))
    d = np.diff(p, axis=0)
    ok = np.linalg.norm(d, axis=1) > 1e-9
    d = _unit(d[ok])
    idx = np.flatnonzero(ok)
    turn = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", d[:-1], d[1:]), -1, 1)))
    corners = idx[1:][turn > 5.0]
    if len(corners):
        near = np.min(np.abs(s[k][:, None] - s[corners][None, :]), axis=1) < 0.3
        k = np.union1d(k[~near | (k == 0) | (k == len(p) - 1)], corners)
    return p[k], n[k]


def baseline(points: np.ndarray, normals: np.ndarray, tol: float = 0.05):
    """The former exporter: chord decimation by position alone, central tangents."""
    keep, start = [0], 0
    for j in range(2, len(points)):
        a, b = points[start], points[j]
        ab = b - a
        mid = points[start + 1:j]
        t = np.clip((mid - a) @ ab / (ab @ ab), 0, 1)
        if np.linalg.norm(mid - (a + t[:, None] * ab), axis=1).max() > tol:
            keep.append(j - 1)
            start = j - 1
    keep.append(len(points) - 1)
    tangent = np.gradient(points, axis=0)
    k = np.array(keep)
    R = frames_of(points[k], _unit(tangent[k]), normals[k])
    blend = np.where((k > 0) & (k < len(points) - 1), 1.0, 0.0)
    return points[k], R, blend


def evaluate(p: np.ndarray, R: Rotation, blend: np.ndarray, truth_p: np.ndarray,
             truth_R: Rotation) -> tuple[float, float]:
    """Worst position (mm) and orientation (°) error of the sampled motion."""
    tree = cKDTree(truth_p)
    ps, Rs = [], []
    L = np.linalg.norm(np.diff(p, axis=0), axis=1)
    for k in range(len(p) - 1):
        if L[k] < 1e-9:
            continue
        r0, r1 = min(blend[k], 0.4 * L[k]), min(blend[k + 1], 0.4 * L[k])
        u = np.linspace(r0 / L[k], 1 - r1 / L[k], max(2, int(L[k] / 0.05)))
        ps.append(p[k] + u[:, None] * (p[k + 1] - p[k]))
        Rs.append(Slerp([0, 1], Rotation.concatenate([R[k], R[k + 1]]))(u))
    for k in range(1, len(p) - 1):  # blend zones: the straight cut
        if blend[k] <= 0 or L[k - 1] < 1e-9 or L[k] < 1e-9:
            continue
        r = min(blend[k], 0.4 * L[k - 1], 0.4 * L[k])
        a = p[k] - r * (p[k] - p[k - 1]) / L[k - 1]
        b = p[k] + r * (p[k + 1] - p[k]) / L[k]
        w = np.linspace(0, 1, 11)
        ps.append(a + w[:, None] * (b - a))
        Ra = Slerp([0, 1], Rotation.concatenate([R[k - 1], R[k]]))([1 - r / L[k - 1]])
        Rb = Slerp([0, 1], Rotation.concatenate([R[k], R[k + 1]]))([r / L[k]])
        Rs.append(Slerp([0, 1], Rotation.concatenate([Ra, Rb]))(w))
    P, Rall = np.vstack(ps), Rotation.concatenate(Rs)
    d, _ = tree.query(P)
    near = tree.query_ball_point(P, d + 0.025)
    worst = max(float(np.degrees((truth_R[i].inv() * Rall[j]).magnitude()).min())
                for j, i in enumerate(near))
    return float(d.max()), worst


def median_time(fn, runs: int = 5) -> float:
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def main() -> None:
    print(HEADER)
    rows = []
    for name, (p, t, n) in seams().items():
        truth_R = frames_of(p, t, n)
        pts, nrm = taught(p, n, count=1000 if name == "helix" else None)
        b = baseline(pts, nrm)
        tb = median_time(lambda pts=pts, nrm=nrm: baseline(pts, nrm))

        def plan(pts=pts, nrm=nrm):
            return plan_motion(torch_frames(pts, nrm, travel_deg=TRAVEL_DEG, kink_deg=1.0))

        m = plan()
        tm = median_time(plan)
        eb = evaluate(*b, p, truth_R)
        em = evaluate(m.p, m.R, m.blend_mm, p, truth_R)
        rows.append({"seam": name, "points": len(pts),
                     "baseline": {"targets": len(b[0]), "pos_mm": float(eb[0]),
                                  "ori_deg": float(eb[1]), "ms": tb * 1e3},
                     "planned": {"targets": len(m), "pos_mm": float(em[0]),
                                 "ori_deg": float(em[1]), "ms": tm * 1e3}})
        print(line(rows[-1]), flush=True)
    doc = {"rows": rows}
    publish("export", doc, table(doc))


if __name__ == "__main__":
    main()
