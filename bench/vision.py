"""Speed of the vision core on simulated 1600×1200 frames, one core.

Medians over N frames of: groove detection on a fresh frame (every call on a frame not
in the cache, as in teaching), groove detection (improved and paper mode), stripes +
triangulation, fusion; and, measured in the same run as the baseline, one read pass
over the image (``image.min(axis=0)``), with each stage's ratio to it. Every stage makes
``--rounds`` passes over all its frames and a frame counts its fastest pass (this VM's
timings jump by 2× from one second to the next; the fastest pass drops those jumps, and
a frame is never timed twice in a row, so it is not measured from a warm cache).

Writes ``bench/results/vision.json`` and the figures' table in the docs from it.

    python bench/vision.py [--frames 100] [--workpieces saddle,flat,scratched]
"""

from __future__ import annotations

import argparse
import os
import time

import cv2
import numpy as np
from _readme import publish

from core.sim.openloop import open_loop_run
from core.sim.rig import default_rig
from core.sim.workpieces import make_workpiece
from core.vision.fusion import FusionParams, fuse, laser_near
from core.vision.groove import GrooveParams, detect_groove
from core.vision.laser import extract_stripes, triangulate

BEGIN, END = "<!-- vision:begin -->", "<!-- vision:end -->"
STAGES = (("read", "read pass: image.min(axis=0)"),
          ("groove_fresh", "LED: groove detection, fresh frame"),
          ("groove", "LED: groove detection (improved)"),
          ("paper", "LED: groove detection (paper mode)"),
          ("stripes", "laser: stripes + triangulation"),
          ("fusion1", "fusion (1 laser frame)"),
          ("fusion", "fusion (4 motion-compensated frames)"))


def cpu_model() -> str:
    """The processor's model name (Linux), empty where it is not known: the ratios to a
    read pass depend on it (memory against arithmetic)."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return ""


def _median_ms(fn, items, rounds: int) -> float:
    """Median over ``items`` of each item's fastest of ``rounds`` passes (ms). A round
    goes through all items, so an item is never repeated while it is in the cache."""
    best = np.full(len(items), np.inf)
    for _ in range(rounds):
        for k, item in enumerate(items):
            t = time.perf_counter()
            fn(item)
            best[k] = min(best[k], time.perf_counter() - t)
    return 1e3 * float(np.median(best))


def measure(workpiece: str, frames_wanted: int, rounds: int) -> dict[str, float]:
    """Median ms per frame of every stage on ``workpiece`` (keys of ``STAGES``)."""
    cal = default_rig().calibration()
    frames = []
    seed = 0
    while sum(f.light == "led" for f in frames) < frames_wanted:
        frames += list(open_loop_run(make_workpiece(workpiece), seed=seed))
        seed += 1
    led = [f for f in frames if f.light == "led"][:frames_wanted]
    laser = [f for f in frames if f.light == "laser"][:frames_wanted]
    read = _median_ms(lambda f: f.image.min(axis=0), led, rounds)
    # a fresh frame, as in teaching: one call per frame, each frame new to the cache (a
    # 2 MB write in between evicts the previous one from L2)
    scratch = np.zeros(1 << 21, np.uint8)

    def fresh(f):
        scratch[:] += 1
        t = time.perf_counter()
        detect_groove(f.image)
        return time.perf_counter() - t

    best = np.full(len(led), np.inf)  # (each call fresh; a frame counts its fastest)
    for _ in range(rounds):
        for k, f in enumerate(led):
            best[k] = min(best[k], fresh(f))
    groove_fresh = 1e3 * float(np.median(best))
    groove = _median_ms(lambda f: detect_groove(f.image), led, rounds)
    paper = _median_ms(lambda f: detect_groove(f.image, GrooveParams.paper()), led, rounds)
    stripes = _median_ms(lambda f: triangulate(extract_stripes(f.image, cal), cal), laser,
                         rounds)
    # fusion inputs prepared outside the timed call
    pts = [triangulate(extract_stripes(f.image, cal), cal) for f in laser]
    inputs = []
    for i, f in enumerate(led[: len(pts) - 3]):
        near = [(pts[j], laser[j].stage) for j in range(max(i - 1, 0), i + 3)]
        inputs.append((detect_groove(f.image), laser_near(near, cal, f.stage)))
    fusion = _median_ms(lambda gp: fuse(gp[0], gp[1], cal, FusionParams()), inputs, rounds)
    # one laser frame, the next (what a causal fusion has as soon as the LED frame is in)
    single = [(g, laser_near([(pts[i], laser[i].stage)], cal, f.stage))
              for i, (f, (g, _)) in enumerate(zip(led, inputs, strict=False))]
    fusion1 = _median_ms(lambda gp: fuse(gp[0], gp[1], cal, FusionParams()), single, rounds)
    return {"read": read, "groove_fresh": groove_fresh, "groove": groove, "paper": paper,
            "stripes": stripes, "fusion": fusion, "fusion1": fusion1, "led_frames": len(led),
            "laser_frames": len(laser)}


def table(doc: dict) -> str:
    """The docs' table, from the results (generated, never typed)."""
    names = list(doc["workpieces"])
    cpu = f" ({doc['cpu']})" if doc.get("cpu") else ""
    lines = [f"`bench/vision.py` on {doc['cores']} cores{cpu}, OpenCV threads 1, 1600×1200 "
             f"frames, {doc['frames']} LED and laser frames per workpiece, per frame the "
             f"fastest of {doc['rounds']} rounds, medians over frames "
             "(`bench/results/vision.json`): ms per frame (× one read pass of the image, "
             "measured in the same run).", "",
             "| stage | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for key, title in STAGES:
        cells = []
        for n in names:
            m = doc["workpieces"][n]
            if key not in m:
                cells.append("–")
                continue
            cells.append(f"{m[key]:.3f}" if key == "read"
                         else f"{m[key]:.2f} ({m[key] / m['read']:.1f}×)")
        lines.append(f"| {title} | " + " | ".join(cells) + " |")
    lines.append("| paper mode / improved | " + " | ".join(
        f"{doc['workpieces'][n]['paper'] / doc['workpieces'][n]['groove']:.1f}× slower"
        for n in names) + " |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=100, help="LED and laser frames each")
    ap.add_argument("--workpieces", default="saddle,flat,scratched")
    ap.add_argument("--rounds", type=int, default=3,
                    help="passes over the frames; a frame counts its fastest pass")
    ap.add_argument("--no-write", action="store_true", help="print only")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    doc: dict = {"frames": args.frames, "rounds": args.rounds, "cores": os.cpu_count(),
                 "cpu": cpu_model(),
                 "workpieces": {}}
    for name in args.workpieces.split(","):
        m = measure(name, args.frames, args.rounds)
        doc["workpieces"][name] = m
        print(f"workpiece {name}, {m['led_frames']} LED and {m['laser_frames']} laser "
              f"frames, 1600×1200, OpenCV threads 1; per frame the fastest of "
              f"{args.rounds} rounds, medians over frames")
        print(f"{'stage':<40} {'median ms':>10} {'× read pass':>12}")
        for key, title in STAGES:
            print(f"{title:<40} {m[key]:>10.3f} {m[key] / m['read']:>12.1f}")
        print(f"improved groove vs paper mode: {m['paper'] / m['groove']:.1f}× faster")
    if not args.no_write:
        publish("vision", doc, table(doc))


if __name__ == "__main__":
    main()
