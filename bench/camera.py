"""A session through a real camera SDK: pylon's camera emulation playing a recording
(``core/camera/emulation.py``) against the replay of the same recording in the same run,
as frames per second and latency (medians of 3 runs each).

Latency: from the moment the source hands a frame to the session (the grab result
returned by pylon; the frame read from disk for the replay) to the moment the session
publishes the first seam points of that LED frame, median and p99. Two ways of
publishing, measured in the same run: ``window`` (the baseline: an LED frame waits for
the laser frames of the next 3.5 frame periods, so its latency is bounded below by that
wait in wall-clock time) and ``causal`` (the default: fused at once with the laser
frames already received, moved by the stage's displacement, then replaced by the
window's fusion when it closes). Unpaced runs go as fast as frames decode, the paced run
streams at the recording's frame rate as a camera does; the goal is one frame period +
5 ms.

    python bench/camera.py [--recording DIR] [--runs 3]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from _readme import publish as publish_results

from core.camera.basler import BaslerOptions
from core.camera.emulation import playback
from core.camera.source import CameraSource
from core.formats.recording import Recording
from core.sim.record import record
from core.sim.workpieces import make_workpiece
from core.teach.session import TeachingSession, TeachParams
from core.teach.sources import RecordingSource


class Timed:
    """A frame source that notes when it handed each frame over (host clock)."""

    def __init__(self, inner: Any) -> None:
        self.inner, self.handed = inner, {}

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def read(self):
        frame = self.inner.read()
        if frame is not None:
            self.handed[frame.index] = time.perf_counter()
        return frame


def _run(source: Any, publish: str = "causal") -> tuple[float, list[float], int]:
    """(frames/s, latencies in ms, frames) of one session over ``source``."""
    timed = Timed(source)
    session = TeachingSession(timed, TeachParams(publish=publish))  # type: ignore[arg-type]
    published: dict[int, float] = {}

    done = threading.Event()

    def watch() -> None:
        seen = 0
        while True:
            ended = done.is_set()
            raw = session.snapshot().raw
            now = time.perf_counter()
            for chunk in raw[seen:]:
                published.setdefault(int(chunk.frame[0]), now)
            seen = len(raw)
            if ended:
                return
            time.sleep(0.0005)

    t0 = time.perf_counter()
    session.start()
    watcher = threading.Thread(target=watch)
    watcher.start()
    session.join()
    elapsed = time.perf_counter() - t0
    done.set()
    watcher.join()
    st = session.snapshot()
    assert st.state == "done", st.reason
    lat = [1e3 * (published[k] - timed.handed[k]) for k in published if k in timed.handed]
    return st.frames / elapsed, lat, st.frames


def _camera(rec: Recording, live: bool) -> CameraSource:
    grabber, stage = playback(rec, BaslerOptions(frame_rate=rec.fps), live=live)
    return CameraSource(grabber, rec.calibration, stage=stage, fps=rec.fps)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--recording", type=Path, default=None,
                    help="recording to play (default: one recorded here, the S-curve)")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--no-write", action="store_true", help="print only")
    args = ap.parse_args()
    os.environ.setdefault("PYLON_CAMEMU", "1")  # (before pylon's first enumeration)
    cv2.setNumThreads(1)
    with tempfile.TemporaryDirectory() as tmp:
        rec_dir = args.recording
        if rec_dir is None:
            rec_dir = Path(tmp) / "rec"
            record(make_workpiece("s_curve"), rec_dir, frames=150, seed=1)
        rec = Recording.open(rec_dir)
        print(f"recording: {len(rec)} frames of {rec.image_size[0]}×{rec.image_size[1]} "
              f"at {rec.fps:g} fps; {args.runs} runs each, medians")
        rows = []
        for name, make in (("replay (frames from disk)", lambda: RecordingSource(rec_dir)),
                           ("emulated Basler, unpaced", lambda: _camera(rec, live=False)),
                           (f"emulated Basler, paced {rec.fps:g} fps",
                            lambda: _camera(rec, live=True))):
            for publish in ("window", "causal"):
                runs = [_run(make(), publish) for _ in range(args.runs)]
                fps = float(np.median([r[0] for r in runs]))
                lat = np.concatenate([r[1] for r in runs])
                rows.append((name, publish, fps, float(np.median(lat)),
                             float(np.percentile(lat, 99)), runs[0][2]))
        print(f"{'source':34s} {'publish':>8s} {'frames/s':>9s} {'latency median':>15s} "
              f"{'p99':>8s} {'frames':>7s}")
        for name, publish, fps, med, p99, n in rows:
            print(f"{name:34s} {publish:>8s} {fps:9.1f} {med:12.1f} ms {p99:5.1f} ms {n:7d}")
        goal = 1e3 / rec.fps + 5.0
        print(f"goal: one frame period + 5 ms = {goal:.1f} ms; cores: {os.cpu_count()}")
        for k in range(0, len(rows), 2):
            w, c = rows[k], rows[k + 1]
            print(f"{w[0]}: causal / window latency median {c[3] / w[3]:.2f}, p99 "
                  f"{c[4] / w[4]:.2f}; frames/s {c[2] / w[2]:.2f}")
        print(f"ratio emulated unpaced / replay (frames/s, causal): {rows[3][2] / rows[1][2]:.2f}")
        doc = {"fps": rec.fps, "runs": args.runs, "cores": os.cpu_count(), "goal_ms": goal,
               "rows": [{"source": name, "publish": publish, "fps": fps, "median_ms": med,
                         "p99_ms": p99, "frames": n}
                        for name, publish, fps, med, p99, n in rows]}
        print(paragraph(doc))
        if not args.no_write:
            publish_results("camera", doc, paragraph(doc))


BEGIN, END = "<!-- camera:begin -->", "<!-- camera:end -->"


def paragraph(doc: dict) -> str:
    """The README's latency lines, from the results (generated, never typed)."""
    rows = {(r["source"], r["publish"]): r for r in doc["rows"]}
    paced = next(s for s, _ in rows if s.startswith("emulated Basler, paced"))
    replay = "replay (frames from disk)"
    c, w = rows[(paced, "causal")], rows[(paced, "window")]
    rc, rw = rows[(replay, "causal")], rows[(replay, "window")]
    return (f"Latency from an LED frame's arrival to its published seam point "
            f"(`bench/camera.py`, {doc['runs']} runs, {doc['cores']} cores): on pylon's "
            f"emulation paced at {doc['fps']:g} fps {c['median_ms']:.1f} ms median, "
            f"{c['p99_ms']:.1f} ms p99 (the goal: one frame period + 5 ms = "
            f"{doc['goal_ms']:.1f} ms), where waiting for the pairing window took "
            f"{w['median_ms']:.0f} / {w['p99_ms']:.0f} ms in the same run; on replay "
            f"{rc['median_ms']:.1f} / {rc['p99_ms']:.1f} ms (window: {rw['median_ms']:.0f} / "
            f"{rw['p99_ms']:.0f} ms). The point is fused at once with the laser frames "
            "already received and refined when the window closes: the final path is the "
            "window's.")

if __name__ == "__main__":
    main()
