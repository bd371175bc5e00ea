"""Throughput of the teaching engine: replay of a recording and closed-loop teaching on
the twin, each against its own baseline measured in the same run (decoding the frames
only; rendering the frames only), as frames per second (medians of 3 runs).

    python bench/teach.py [--workpiece flat] [--recording DIR]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from core.formats.recording import Recording
from core.sim.record import record
from core.sim.source import SimulatedSource
from core.sim.workpieces import make_workpiece
from core.teach.session import TeachingSession
from core.teach.sources import RecordingSource


def _fps(fn, runs: int = 3) -> float:
    rates = []
    for _ in range(runs):
        t = time.perf_counter()
        n = fn()
        rates.append(n / (time.perf_counter() - t))
    return float(np.median(rates))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workpiece", default="flat")
    ap.add_argument("--recording", type=Path, default=None,
                    help="recording to replay (default: one recorded here)")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    with tempfile.TemporaryDirectory() as tmp:
        rec_dir = args.recording
        if rec_dir is None:
            rec_dir = Path(tmp) / "rec"
            record(make_workpiece(args.workpiece), rec_dir)
        rec = Recording.open(rec_dir)

        def decode() -> int:
            for i in range(len(rec)):
                rec.image(i)
            return len(rec)

        def replay() -> int:
            st = TeachingSession(RecordingSource(rec_dir)).run()
            assert st.state == "done", st.reason
            return st.frames

        wp = make_workpiece(args.workpiece)

        def render() -> int:
            src = SimulatedSource(wp)
            n = 0
            while src.read() is not None:
                n += 1
            return n

        def teach() -> int:
            st = TeachingSession(SimulatedSource(wp)).run()
            assert st.state == "done", st.reason
            return st.frames

        rates = {"replay: decoding only (baseline)": _fps(decode),
                 "replay: full teaching": _fps(replay),
                 "closed loop: rendering only (baseline)": _fps(render),
                 "closed loop: full teaching": _fps(teach)}
    print(f"workpiece {args.workpiece}, {len(rec)} recorded frames, 1600×1200, one core")
    print(f"{'':<40} {'frames/s':>9}")
    for name, r in rates.items():
        print(f"{name:<40} {r:>9.1f}")
    keys = list(rates)
    print(f"replay costs {rates[keys[0]] / rates[keys[1]]:.2f}× decoding alone; closed-loop "
          f"teaching {rates[keys[2]] / rates[keys[3]]:.2f}× rendering alone")


if __name__ == "__main__":
    main()
