"""Throughput of the teaching engine on one recording, every figure against its baseline
measured in the same run (medians of ``--runs``):

- **in memory**: the frames decoded beforehand, the session over them as fast as it
  goes (decode excluded) — the engine's own frames per second;
- **replay from disk** against the **decode rate** of the same PNGs (each read and
  decoded in turn, nothing else): the replay decodes ahead in a thread pool
  (``RecordingSource(prefetch=…)``), the baseline reads each frame when asked
  (``prefetch=0``, the code path before).

Writes ``bench/results/throughput.json`` and the README's lines.

    python bench/throughput.py [--frames 300] [--runs 3]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
from _readme import publish

from core.formats.recording import Recording
from core.sim.record import record
from core.sim.workpieces import make_workpiece
from core.teach.session import TeachingSession
from core.teach.sources import Frame, RecordingSource

BEGIN, END = "<!-- throughput:begin -->", "<!-- throughput:end -->"


class InMemory:
    """The recording's frames decoded beforehand (a replay with no decoding)."""

    closed_loop = False
    vy = 0.0

    def __init__(self, rec: Recording, frames: list[Frame]) -> None:
        self.calibration, self.fps, self.name = rec.calibration, rec.fps, "in memory"
        self._frames, self._next = frames, 0

    def read(self) -> Frame | None:
        if self._next >= len(self._frames):
            return None
        self._next += 1
        return self._frames[self._next - 1]

    def command_velocity(self, vx: float, vy: float | None = None) -> None:
        pass

    def at_limit(self) -> bool:
        return False

    def close(self) -> None:
        self._next = len(self._frames)


def _session_fps(source) -> tuple[float, int]:
    session = TeachingSession(source)
    t0 = time.perf_counter()
    st = session.run()
    elapsed = time.perf_counter() - t0
    assert st.state == "done", st.reason
    return st.frames / elapsed, st.frames


def _decode_fps(rec: Recording, n: int) -> float:
    t0 = time.perf_counter()
    for i in range(n):
        data = np.fromfile(rec.path / rec.frames[i].file, np.uint8)
        cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    return n / (time.perf_counter() - t0)


def measure(rec_dir: Path, runs: int) -> dict:
    rec = Recording.open(rec_dir)
    src = RecordingSource(rec_dir, prefetch=0)
    frames = []
    while (f := src.read()) is not None:
        frames.append(f)
    out: dict = {"frames": len(rec), "image_size": list(rec.image_size), "runs": runs,
                 "cores": os.cpu_count()}
    rows: dict[str, list[float]] = {"in_memory": [], "replay": [], "replay_baseline": [],
                                    "decode": []}
    for _ in range(runs):  # interleaved: the machine's noise falls on all alike
        fps, n = _session_fps(InMemory(rec, frames))
        rows["in_memory"].append(fps)
        rows["replay"].append(_session_fps(RecordingSource(rec_dir))[0])
        rows["replay_baseline"].append(_session_fps(RecordingSource(rec_dir, prefetch=0))[0])
        rows["decode"].append(_decode_fps(rec, n))
    for k, v in rows.items():
        out[k + "_fps"] = float(np.median(v))
    out["session_frames"] = n
    out["replay_over_decode"] = out["replay_fps"] / out["decode_fps"]
    out["baseline_over_decode"] = out["replay_baseline_fps"] / out["decode_fps"]
    return out


def paragraph(doc: dict) -> str:
    w, h = doc["image_size"]
    return (f"Throughput (`bench/throughput.py`, {doc['cores']} cores, "
            f"{doc['session_frames']} frames of {w}×{h}, medians of {doc['runs']} runs): the "
            "engine, one worker thread, takes "
            f"{doc['in_memory_fps']:.0f} frames/s with the frames in memory; a replay "
            f"from disk runs at {doc['replay_fps']:.0f} frames/s, "
            f"{doc['replay_over_decode']:.2f}× the {doc['decode_fps']:.0f} frames/s at "
            "which the same PNGs merely decode one after another (the replay decodes ahead "
            "in a thread pool; reading "
            f"each frame when asked gave {doc['baseline_over_decode']:.2f}×).")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--no-write", action="store_true", help="print only")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    with tempfile.TemporaryDirectory() as tmp:
        rec_dir = Path(tmp) / "rec"
        record(make_workpiece("flat"), rec_dir, frames=args.frames, seed=21)
        doc = measure(rec_dir, args.runs)
    for k, v in doc.items():
        print(f"{k}: {v:.3f}" if isinstance(v, float) else f"{k}: {v}")
    print(paragraph(doc))
    if not args.no_write:
        publish("throughput", doc, paragraph(doc))


if __name__ == "__main__":
    main()
