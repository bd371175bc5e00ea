"""Speed of the vision core on simulated 1600×1200 frames, one core.

Medians over N frames of: groove detection on a fresh frame (one call per frame, the
frame not in the cache, as in teaching), groove detection (improved and paper mode), stripes +
triangulation, fusion; and, measured in the same run as the baseline, one read pass
over the image (``image.min(axis=0)``), with each stage's ratio to it. Every stage makes
``--rounds`` passes over all its frames and a frame counts its fastest pass (this VM's
timings jump by 2× from one second to the next; the fastest pass drops those jumps, and
a frame is never timed twice in a row, so it is not measured from a warm cache).

    python bench/vision.py [--frames 100] [--workpiece saddle]
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np

from core.sim.openloop import open_loop_run
from core.sim.rig import default_rig
from core.sim.workpieces import make_workpiece
from core.vision.fusion import FusionParams, fuse, laser_near
from core.vision.groove import GrooveParams, detect_groove
from core.vision.laser import extract_stripes, triangulate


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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=100, help="LED and laser frames each")
    ap.add_argument("--workpiece", default="saddle")
    ap.add_argument("--rounds", type=int, default=3,
                    help="passes over the frames; a frame counts its fastest pass")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    cal = default_rig().calibration()
    frames = []
    seed = 0
    while sum(f.light == "led" for f in frames) < args.frames:
        frames += list(open_loop_run(make_workpiece(args.workpiece), seed=seed))
        seed += 1
    led = [f for f in frames if f.light == "led"][: args.frames]
    laser = [f for f in frames if f.light == "laser"][: args.frames]
    read = _median_ms(lambda f: f.image.min(axis=0), led, args.rounds)
    # a fresh frame, as in teaching: one call per frame, each frame new to the cache (a
    # 2 MB write in between evicts the previous one from L2)
    scratch = np.zeros(1 << 21, np.uint8)

    def fresh(f):
        scratch[:] += 1
        t = time.perf_counter()
        detect_groove(f.image)
        return time.perf_counter() - t

    groove_fresh = 1e3 * float(np.median([fresh(f) for f in led]))
    groove = _median_ms(lambda f: detect_groove(f.image), led, args.rounds)
    paper = _median_ms(lambda f: detect_groove(f.image, GrooveParams.paper()), led, args.rounds)
    stripes = _median_ms(lambda f: triangulate(extract_stripes(f.image, cal), cal), laser,
                         args.rounds)
    # fusion inputs prepared outside the timed call
    pts = [triangulate(extract_stripes(f.image, cal), cal) for f in laser]
    inputs = []
    for i, f in enumerate(led[: len(pts) - 3]):
        near = [(pts[j], laser[j].stage) for j in range(max(i - 1, 0), i + 3)]
        inputs.append((detect_groove(f.image), laser_near(near, cal, f.stage)))
    fusion = _median_ms(lambda gp: fuse(gp[0], gp[1], cal, FusionParams()), inputs, args.rounds)
    print(f"workpiece {args.workpiece}, {len(led)} LED and {len(laser)} laser frames, "
          f"1600×1200, OpenCV threads 1; per frame the fastest of {args.rounds} rounds, "
          "medians over frames")
    print(f"{'stage':<40} {'median ms':>10} {'× read pass':>12}")
    for name, ms in (("read pass: image.min(axis=0)", read),
                     ("LED: groove detection, fresh frame", groove_fresh),
                     ("LED: groove detection (improved)", groove),
                     ("LED: groove detection (paper mode)", paper),
                     ("laser: stripes + triangulation", stripes),
                     ("fusion (4 motion-compensated frames)", fusion)):
        print(f"{name:<40} {ms:>10.3f} {ms / read:>12.1f}")
    print(f"improved groove vs paper mode: {paper / groove:.1f}× faster")


if __name__ == "__main__":
    main()
