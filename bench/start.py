"""How fast the controls answer over REST: the start request's own latency, start to
"running", and stop to "done", medians of N sessions on the simulated sensor, with the
sensor process spawned ahead of use (the default: imported, and the twin the previous
session asked for built, before the start) against a server that spawns it per session
(``warm_sensor=False``, the baseline, measured in the same run).

Writes ``bench/results/start.json`` and the docs' table from it.

    python bench/start.py [--runs 5] [--workpiece flat]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np
from _readme import publish
from _server import serve

from backend.settings import Settings


def _until(c: httpx.Client, states: tuple[str, ...], timeout: float = 120.0) -> float:
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < timeout:
        if c.get("/api/status").json()["state"] in states:
            return time.perf_counter() - t0
        time.sleep(0.01)
    raise RuntimeError(f"no state {states} within {timeout} s")


def measure(warm: bool, runs: int, workpiece: str) -> dict[str, float]:
    out: dict[str, list[float]] = {"request": [], "running": [], "stopped": []}
    with tempfile.TemporaryDirectory() as tmp:
        server, thread, url = serve(Settings(data_dir=Path(tmp), preview=False,
                                             viser_enabled=False, warm_sensor=warm))
        try:
            with httpx.Client(base_url=url, timeout=120) as c:
                for k in range(runs + 1):  # the first one warms this process up
                    if warm:  # the spare process of the previous session is ready:
                        # imported, and the twin the last session asked for built
                        spare = server.app.state.service
                        while spare.spare.process is None:
                            time.sleep(0.05)
                        if not spare.spare.process.wait_ready(60.0):
                            raise RuntimeError("the spare sensor process is not ready")
                    t0 = time.perf_counter()
                    r = c.post("/api/teach/start", json={
                        "source": {"kind": "simulated", "workpiece": workpiece,
                                   "realtime": True}})
                    r.raise_for_status()
                    request = time.perf_counter() - t0
                    running = request + _until(c, ("running",))
                    time.sleep(0.5)
                    t1 = time.perf_counter()
                    c.post("/api/teach/stop").raise_for_status()
                    stopped = time.perf_counter() - t1 + _until(c, ("done", "error"))
                    if k:
                        out["request"].append(request)
                        out["running"].append(running)
                        out["stopped"].append(stopped)
        finally:
            server.should_exit = True
            thread.join(10)
    return {k: 1e3 * float(np.median(v)) for k, v in out.items()}


ROWS = (("request", "POST /api/teach/start answers"), ("running", "start → running"),
        ("stopped", "stop → done"))
BEGIN, END = "<!-- start:begin -->", "<!-- start:end -->"


def table(doc: dict) -> str:
    """The docs' table, from the results (generated, never typed)."""
    lines = [f"`bench/start.py`: simulated `{doc['workpiece']}`, medians of {doc['runs']} "
             f"sessions over REST on {doc['cores']} cores, ms (`bench/results/start.json`); "
             "the baseline spawns the sensor process per session, measured in the same run; "
             "ahead, the spare process has imported the simulator and built the twin the "
             "previous session asked for (the same part again) before the start.",
             "", "| | spawned per session (baseline) | spawned ahead | ratio |",
             "|---|---|---|---|"]
    for key, title in ROWS:
        cold, warm = doc["cold"][key], doc["warm"][key]
        lines.append(f"| {title} | {cold:.0f} | {warm:.0f} | {cold / max(warm, 1e-9):.1f} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--workpiece", default="flat")
    ap.add_argument("--no-write", action="store_true", help="print only")
    args = ap.parse_args()
    cold = measure(False, args.runs, args.workpiece)
    warm = measure(True, args.runs, args.workpiece)
    print(f"simulated {args.workpiece}, medians of {args.runs} sessions over REST (ms)")
    print(f"{'':<34} {'per-session spawn':>18} {'spawned ahead':>14} {'ratio':>6}")
    for key, title in ROWS:
        print(f"{title:<34} {cold[key]:>18.0f} {warm[key]:>14.0f} "
              f"{cold[key] / max(warm[key], 1e-9):>6.1f}")
    doc = {"workpiece": args.workpiece, "runs": args.runs, "cores": os.cpu_count(),
           "cold": cold, "warm": warm}
    if not args.no_write:
        publish("start", doc, table(doc))


if __name__ == "__main__":
    main()
