"""Benchmark of the simulator: frames per second of LED and laser frames, one core.

Prints medians over N frames per workpiece and, as a baseline measured in the same run,
one read pass over a frame (``image.min(axis=0)``) and the ratio to it (machines here are
noisy: compare ratios, not absolute times).

    python bench/sim.py [--frames 60] [--workpieces flat,saddle]
"""

from __future__ import annotations

import argparse
import itertools
import time

import cv2
import numpy as np

from core.sim.openloop import start_stage
from core.sim.render import Renderer
from core.sim.rig import default_rig
from core.sim.workpieces import WORKPIECES, make_workpiece


def _median_ms(fn, n: int) -> float:
    times = []
    for _ in range(n):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1e3 * float(np.median(times))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--workpieces", default=",".join(WORKPIECES))
    args = ap.parse_args()
    cv2.setNumThreads(1)
    rig = default_rig()
    rng = np.random.default_rng(0)
    img = np.random.default_rng(0).integers(0, 256, (1200, 1600), dtype=np.uint8)
    read_ms = _median_ms(lambda: img.min(axis=0), 200)
    print(f"baseline: one read pass over a 1600×1200 frame (image.min(axis=0)) "
          f"{read_ms:.3f} ms, OpenCV threads: 1")
    print(f"{'workpiece':<10} {'light':<6} {'median ms':>10} {'fps':>7} {'× read pass':>12}")
    allt = {"led": [], "laser": []}
    for name in args.workpieces.split(","):
        r = Renderer(rig, make_workpiece(name))
        stages = [start_stage(r, y) for y in np.linspace(*r.wp.y_range, 8)]
        for light in ("led", "laser"):
            cycle = itertools.cycle(stages)

            def frame(r=r, light=light, cycle=cycle) -> None:
                r.render(light, next(cycle), [0.0, -38.3], rng)

            ms = _median_ms(frame, args.frames)
            allt[light].append(ms)
            print(f"{name:<10} {light:<6} {ms:>10.2f} {1e3 / ms:>7.1f} {ms / read_ms:>12.0f}")
    for light, ms in allt.items():
        m = float(np.median(ms))
        print(f"{'all':<10} {light:<6} {m:>10.2f} {1e3 / m:>7.1f} {m / read_ms:>12.0f}")


if __name__ == "__main__":
    main()
