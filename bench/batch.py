"""Archive re-evaluation throughput: a serial loop (one recording after the other, in this
process, as ``seamteach replay`` in a shell loop would: its frames decoded ahead in a pool
of 2 threads) against ``seamteach batch`` on a Dask ``LocalCluster`` with 1 and 2 worker
processes (each one core: it decodes its own frames; and, as before, each decoding ahead
in a pool of 2 threads), on the same generated archive in one run: recordings/s, frames/s,
the ratios to the serial loop and to one worker (median of 3 runs each).

The scheduler's overhead per recording: the 1-worker cluster's time over a serial loop
that also decodes in its own thread (the same work, one core), minus 1 — cluster
start-up excluded (a batch pays it once).

Writes ``bench/results/batch.json`` and the docs' table from it.

    python bench/batch.py [--recordings 20] [--frames 60]
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
from _readme import publish

from backend.services.batch import WORKER_DECODE_THREADS, local_cluster, run_batch
from core.archive.results import ResultsFolder, prepare_worker, reteach_into
from core.archive.reteach import find_recordings
from core.sim.record import record
from core.sim.workpieces import make_workpiece


def _serial(archive: Path, out: Path, decode_threads: int) -> tuple[float, int]:
    t0 = time.perf_counter()
    frames = 0
    for rel in find_recordings(archive):
        frames += int(reteach_into(str(out), str(archive), rel, {}, decode_threads)["frames"]
                      or 0)
    return time.perf_counter() - t0, frames


def _cluster(archive: Path, out: Path, workers: int,
             decode_threads: int = WORKER_DECODE_THREADS) -> tuple[float, int]:
    from distributed import Client, wait

    with local_cluster(workers, dashboard=False) as cluster, Client(cluster) as client:
        client.run(prepare_worker)  # as seamteach batch does, before the first task
        rels = find_recordings(archive)
        t0 = time.perf_counter()
        futures = [client.submit(reteach_into, str(out), str(archive), rel, {},
                                 decode_threads, pure=False)  # as seamteach batch does
                   for rel in rels]
        wait(futures)
        elapsed = time.perf_counter() - t0
        frames = sum(int(f.result()["frames"] or 0) for f in futures)
    return elapsed, frames


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--recordings", type=int, default=20)
    ap.add_argument("--frames", type=int, default=60, help="frames per recording")
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    with tempfile.TemporaryDirectory() as tmp:
        archive = Path(tmp) / "archive"
        pieces = ("flat", "s_curve", "corner", "saddle")
        for k in range(args.recordings):
            name = pieces[k % len(pieces)]
            record(make_workpiece(name, seed=k), archive / f"cell-{k % 4}" / f"{name}-{k:03d}",
                   frames=args.frames, seed=k)
        n = len(find_recordings(archive))
        print(f"archive: {n} recordings × {args.frames} frames (1600×1200 PNG); "
              f"{args.runs} runs each, medians; {os.cpu_count()} cores")
        rows = []
        for label, fn in (("serial loop (decode pool of 2)", lambda out: _serial(archive, out, 2)),
                          ("serial loop, one core", lambda out: _serial(archive, out, 0)),
                          ("LocalCluster, 1 worker", lambda out: _cluster(archive, out, 1)),
                          ("LocalCluster, 2 workers", lambda out: _cluster(archive, out, 2)),
                          ("2 workers, each a decode pool of 2 (before)",
                           lambda out: _cluster(archive, out, 2, 2))):
            times, frames = [], 0
            for run in range(args.runs):
                out = Path(tmp) / f"out-{len(rows)}-{run}"
                t, frames = fn(out)
                times.append(t)
                assert len(ResultsFolder(out).rows()) == n
                shutil.rmtree(out)
            rows.append((label, float(np.median(times)), frames))
        base, one_core, one = rows[0][1], rows[1][1], rows[2][1]
        print(f"{'':44s} {'seconds':>8s} {'recordings/s':>13s} {'frames/s':>9s} "
              f"{'× serial':>9s} {'× 1 worker':>10s}")
        for label, t, frames in rows:
            print(f"{label:44s} {t:8.2f} {n / t:13.2f} {frames / t:9.1f} {base / t:9.2f} "
                  f"{one / t:10.2f}")
        overhead = one / one_core - 1.0
        print(f"scheduler overhead per recording (1 worker vs the one-core serial loop): "
              f"{100 * overhead:+.1f} % ({1e3 * (one - one_core) / n:+.0f} ms a recording)")
        # the whole entry point (what `seamteach batch replay` runs), then resumed
        out = Path(tmp) / "results"
        first = run_batch(archive, out)
        again = run_batch(archive, out)
        scored = [r for r in first.rows if r.get("rms_mm") is not None]
        print(f"seamteach batch replay: {first.taught} re-taught, {first.failed} failed in "
              f"{first.seconds:.1f} s (cluster start included); rerun: {again.skipped} "
              f"skipped, {again.taught} re-taught in {again.seconds:.1f} s; RMS vs ground "
              f"truth over {len(scored)} recordings: median "
              f"{np.median([r['rms_mm'] for r in scored]):.4f} mm, worst "
              f"{max(r['worst_mm'] for r in scored):.4f} mm")
        doc = {"recordings": n, "frames": args.frames, "runs": args.runs,
               "cores": os.cpu_count(),
               "rows": [{"label": label, "seconds": t, "frames": fr} for label, t, fr in rows],
               "batch": {"taught": first.taught, "failed": first.failed,
                         "seconds": first.seconds, "rerun_skipped": again.skipped,
                         "rerun_taught": again.taught, "rerun_seconds": again.seconds,
                         "scored": len(scored),
                         "median_rms_mm": float(np.median([r["rms_mm"] for r in scored])),
                         "worst_mm": float(max(r["worst_mm"] for r in scored))}}
        publish("batch", doc, table(doc))


BEGIN, END = "<!-- batch:begin -->", "<!-- batch:end -->"


def table(doc: dict) -> str:
    """The docs' table, from the results (generated, never typed)."""
    n, base = doc["recordings"], doc["rows"][0]["seconds"]
    one_core, one = doc["rows"][1]["seconds"], doc["rows"][2]["seconds"]
    lines = [f"`bench/batch.py` on {doc['cores']} cores: {n} recordings × {doc['frames']} "
             f"frames (1600×1200 PNG), medians of {doc['runs']} runs, against a serial loop "
             "in one process that decodes ahead in a pool of 2 threads (the baseline, same "
             "run; `bench/results/batch.json`); a batch worker is one core (it decodes its "
             "own frames).", "",
             "| | seconds | recordings/s | frames/s | × serial | × 1 worker |",
             "|---|---|---|---|---|---|"]
    for r in doc["rows"]:
        t = r["seconds"]
        lines.append(f"| {r['label']} | {t:.2f} | {n / t:.2f} | {r['frames'] / t:.1f} | "
                     f"{base / t:.2f} | {one / t:.2f} |")
    b = doc["batch"]
    over = one / one_core - 1.0
    lines += ["", f"Scheduler overhead per recording (1 worker vs the one-core serial loop): "
              f"{100 * over:+.1f} %. "
              f"`seamteach batch replay`: {b['taught']} re-taught, {b['failed']} failed in "
              f"{b['seconds']:.1f} s (cluster start included); rerun: {b['rerun_skipped']} "
              f"skipped, {b['rerun_taught']} re-taught in {b['rerun_seconds']:.1f} s; RMS "
              f"against the ground truth over {b['scored']} recordings: median "
              f"{b['median_rms_mm']:.4f} mm, worst {b['worst_mm']:.4f} mm."]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
