"""Memory of a long teaching run: the process's resident memory (RSS) while the twin is
taught slowly at 100 frames/s (many frames over one plate), sampled as frames arrive,
and the growth after the first 10 % of the frames (a bounded run stays flat there), with
what the session logs per LED frame on disk (the detections, the raw points) and the
peak of Python's allocations while the taught path's file is written at the end (the
detections streamed from the log; the document built whole, as before, beside it). The
run's baseline keeps the detections in memory, as before the log.

Writes ``bench/results/memory.json`` and the docs' paragraph.

Then (unless ``--no-replay``) the same run is recorded (about 1 MB of PNG per frame, in
``--tmp``) and replayed from disk, with and without the detections in memory.

    python bench/memory.py [--speed 150] [--fps 100] [--no-replay]
"""

from __future__ import annotations

import argparse
import gc
import json
import multiprocessing
import os
import tempfile
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from _readme import publish

from core.formats.pathfile import save_path
from core.sim.record import record
from core.sim.source import SimulatedSource
from core.sim.workpieces import make_workpiece
from core.teach.session import SessionState, TeachingSession, result_document
from core.teach.sources import RecordingSource

BEGIN, END = "<!-- memory:begin -->", "<!-- memory:end -->"
PAGE = os.sysconf("SC_PAGE_SIZE")


def rss_mb() -> float:
    """This process's resident memory now (MB)."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * PAGE / 1e6


def _held_bytes(session: TeachingSession) -> tuple[int, int]:
    """Bytes of the detections and of the raw points the session logged (on disk)."""
    det = sum(d.seam_px.nbytes for d in session.detections)
    raw = session.snapshot().raw_count * 14 * 8  # (a row of 14 float64 per point)
    return det, raw


def _peak_mb(write: Callable[[], object]) -> tuple[float, float]:
    """The peak of Python's allocations (tracemalloc, MB) while ``write`` runs, and its
    duration (s; traced, so slower than untraced)."""
    gc.collect()
    tracemalloc.start()
    t0 = time.perf_counter()
    write()
    seconds = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak / 1e6, seconds


def _write_peaks(session: TeachingSession, st: SessionState) -> dict[str, Any]:
    """The taught path's file written the way the console and the CLI write it (the
    detections streamed from the session's log) and, as the baseline, from the document
    built whole in memory, as before: the peak of each, and the same bytes."""
    with tempfile.TemporaryDirectory() as tmp:
        streamed, whole = Path(tmp, "streamed.json"), Path(tmp, "whole.json")
        peak, seconds = _peak_mb(lambda: save_path(
            result_document(session, st, detections=False), streamed, session.detections))
        base_peak, base_seconds = _peak_mb(
            lambda: save_path(result_document(session, st), whole))
        same = streamed.read_bytes() == whole.read_bytes()
        size = streamed.stat().st_size
    return {"document_mb": size / 1e6, "document_identical": same,
            "document_peak_mb": peak, "document_seconds": seconds,
            "document_peak_whole_mb": base_peak, "document_seconds_whole": base_seconds}


def measure(speed: float, fps: float, seed: int, in_memory: bool = False,
            recording: str | None = None) -> dict:
    """One run of the twin taught live or, with ``recording``, of that recording replayed
    (from disk, decoded ahead); ``in_memory``: the detections kept in a list, as before
    the log (the baseline)."""
    if recording is None:
        wp = make_workpiece("flat", seed=seed)
        source: Any = SimulatedSource(wp, fps=fps, speed_mm_min=speed, seed=seed)
    else:
        source = RecordingSource(recording)
    session = TeachingSession(source)
    if in_memory:
        session.detections = []  # type: ignore[assignment]
    samples: list[tuple[int, float]] = [(0, rss_mb())]
    session.start()
    while session.alive:
        time.sleep(0.25)
        samples.append((session.snapshot().frames, rss_mb()))
    session.join()
    st = session.snapshot()
    assert st.state == "done", st.reason
    frames = np.array([s[0] for s in samples], float)
    rss = np.array([s[1] for s in samples])
    after = frames >= 0.1 * st.frames
    slope = float(np.polyfit(frames[after], rss[after], 1)[0]) if after.sum() > 3 else 0.0
    det, raw = _held_bytes(session)
    written = _write_peaks(session, st)
    return {"frames": st.frames, "led_frames": st.led_frames, "speed_mm_min": speed,
            "fps": fps, "rss_start_mb": float(rss[0]),
            "rss_at_10pct_mb": float(rss[after][0]) if after.any() else float(rss[-1]),
            "rss_end_mb": float(rss[-1]), "growth_mb_per_1000_frames": 1e3 * slope,
            "detections_bytes_per_led_frame": det / max(st.led_frames, 1),
            "raw_bytes_per_led_frame": raw / max(st.led_frames, 1), **written,
            "samples": [[int(f), round(r, 1)] for f, r in samples]}


def paragraph(doc: dict) -> str:
    m = doc["run"]
    per_50k = m["growth_mb_per_1000_frames"] * 50.0
    doc_50k = m["document_mb"] * 50_000 / max(m["frames"], 1)
    return (f"Memory of a long run (`bench/memory.py`, {doc['cores']} cores: the flat plate "
            f"taught at {m['speed_mm_min']:g} mm/min and {m['fps']:g} frames/s, "
            f"{m['frames']} frames): resident memory {m['rss_at_10pct_mb']:.0f} MB after the "
            f"first 10 % of the frames, {m['rss_end_mb']:.0f} MB at the end — "
            f"{m['growth_mb_per_1000_frames']:.2f} MB more per 1000 frames, "
            f"{per_50k:.0f} MB over 50 000 (with the detections kept in memory, as before, "
            f"{doc['baseline']['growth_mb_per_1000_frames']:.2f} MB per 1000 frames in the "
            f"same run). Per LED frame the session writes "
            f"{m['detections_bytes_per_led_frame'] / 1e3:.1f} kB of detected groove to its "
            f"log on disk and {m['raw_bytes_per_led_frame'] / 1e3:.1f} kB of fused raw "
            f"points to another (the few not yet final stay in memory). The taught path's "
            f"file, {m['document_mb']:.1f} MB ({doc_50k:.0f} MB at 50 000 frames), is "
            f"written with the detections streamed from the log: Python's allocations "
            f"peaked at {m['document_peak_mb']:.1f} MB while it was written "
            f"({m['document_peak_mb'] / m['document_mb']:.1f}× the file; built whole in "
            f"memory, as before, {m['document_peak_whole_mb']:.1f} MB, "
            f"{m['document_peak_whole_mb'] / m['document_mb']:.1f}× — "
            f"{m['document_peak_whole_mb'] * 50_000 / max(m['frames'], 1) / 1e3:.1f} GB at "
            f"50 000 frames; the same bytes: {'yes' if m['document_identical'] else 'NO'})."
            + replay_sentence(doc))


def replay_sentence(doc: dict) -> str:
    r = doc.get("replay")
    if r is None:
        return ""
    return (f" An open-loop recording of the same plate and speed, replayed from disk "
            f"({r['frames']} frames, {doc['replay_gb']:.1f} GB of PNGs, decoded ahead in a "
            f"thread pool), held "
            f"{r['rss_at_10pct_mb']:.0f} MB after the first 10 % of its frames and "
            f"{r['rss_end_mb']:.0f} MB at the end: {r['growth_mb_per_1000_frames']:.2f} MB "
            f"more per 1000 frames ({r['growth_mb_per_1000_frames'] * 50:.0f} MB over "
            f"50 000; with the detections in memory "
            f"{doc['replay_baseline']['growth_mb_per_1000_frames']:.2f} MB per 1000).")

def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speed", type=float, default=150.0, help="mm/min")
    ap.add_argument("--fps", type=float, default=100.0)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--no-replay", action="store_true",
                    help="no recording of the run replayed from disk (~1 MB per frame)")
    ap.add_argument("--tmp", default=None, help="folder for that recording")
    ap.add_argument("--no-write", action="store_true", help="print only")
    args = ap.parse_args()
    # each run in a fresh process: memory freed by one run would hide the other's growth
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(1, maxtasksperchild=1) as pool:
        base = pool.apply(measure, (args.speed, args.fps, args.seed, True))
        run = pool.apply(measure, (args.speed, args.fps, args.seed))
    doc: dict[str, Any] = {"cores": os.cpu_count(), "baseline": base, "run": run}
    if not args.no_replay:
        with tempfile.TemporaryDirectory(dir=args.tmp) as tmp:
            out = Path(tmp, "long")
            wp = make_workpiece("flat", seed=args.seed)
            print(f"recording the run ({run['frames']} frames) …", flush=True)
            record(wp, out, None, speed_mm_min=args.speed, fps=args.fps, seed=args.seed)
            doc["replay_gb"] = sum(f.stat().st_size for f in out.rglob("*")) / 1e9
            with ctx.Pool(1, maxtasksperchild=1) as pool:
                doc["replay_baseline"] = pool.apply(
                    measure, (args.speed, args.fps, args.seed, True, str(out)))
                doc["replay"] = pool.apply(
                    measure, (args.speed, args.fps, args.seed, False, str(out)))
    for key in ("baseline", "run", "replay_baseline", "replay"):
        if key not in doc:
            continue
        print(key, json.dumps({k: v for k, v in doc[key].items() if k != "samples"}, indent=1))
    print(paragraph(doc))
    if not args.no_write:
        publish("memory", doc, paragraph(doc))


if __name__ == "__main__":
    main()
