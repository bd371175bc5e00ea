"""How fast the controls answer over REST: the start request's own latency, start to
"running", and stop to "done", medians of N sessions on the simulated sensor, as an
operator teaches: each session teaches ``--teach`` s, and the next start comes ``--pause`` s
after the previous one is done. Three servers, in the same run: one that spawns the sensor
process per session (``warm_sensor=False``, the baseline); the default one, whose spare
process for the next session is spawned while a session runs, with the same part again;
and the default one while the operator changes the part (``POST /api/teach/prepare``, as
the console sends when its fields change, ``--setup`` s before each start).

Writes ``bench/results/start.json`` and the docs' table from it.

    python bench/start.py [--runs 5] [--teach 3] [--pause 1] [--setup 3]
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


def measure(warm: bool, runs: int, workpieces: tuple[str, ...], *, teach_s: float,
            pause_s: float, setup_s: float | None) -> dict[str, float]:
    """Medians (ms); ``setup_s``: the part of each start is prepared that long before it
    (None: no prepare)."""
    out: dict[str, list[float]] = {"request": [], "running": [], "stopped": []}
    with tempfile.TemporaryDirectory() as tmp:
        server, thread, url = serve(Settings(data_dir=Path(tmp), preview=False,
                                             viser_enabled=False, warm_sensor=warm))
        try:
            with httpx.Client(base_url=url, timeout=120) as c:
                for k in range(runs + 1):  # the first one warms this process up
                    body = {"source": {"kind": "simulated", "realtime": True,
                                       "workpiece": workpieces[k % len(workpieces)]}}
                    if setup_s is not None:
                        c.post("/api/teach/prepare", json=body).raise_for_status()
                        time.sleep(setup_s)
                    t0 = time.perf_counter()
                    r = c.post("/api/teach/start", json=body)
                    r.raise_for_status()
                    request = time.perf_counter() - t0
                    running = request + _until(c, ("running",))
                    time.sleep(teach_s)
                    t1 = time.perf_counter()
                    c.post("/api/teach/stop").raise_for_status()
                    stopped = time.perf_counter() - t1 + _until(c, ("done", "error"))
                    if k:
                        out["request"].append(request)
                        out["running"].append(running)
                        out["stopped"].append(stopped)
                    time.sleep(pause_s)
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
             f"sessions over REST on {doc['cores']} cores, ms (`bench/results/start.json`), "
             f"as an operator teaches: {doc['teach_s']:g} s per session, the next start "
             f"{doc['pause_s']:g} s after the previous one is done. The baseline spawns the "
             "sensor process per session; the spare process is spawned while a session "
             "runs and builds the twin of the same part again, or, when the operator "
             f"changes the part ({doc['changed_parts']} in turn) {doc['setup_s']:g} s before "
             "the start, the twin `POST /api/teach/prepare` asked for; all in the same run.",
             "", "| | spawned per session (baseline) | spare, same part | ratio "
             "| spare, part changed | ratio |", "|---|---|---|---|---|---|"]
    for key, title in ROWS:
        cold, warm, changed = doc["cold"][key], doc["warm"][key], doc["changed"][key]
        lines.append(f"| {title} | {cold:.0f} | {warm:.0f} | {cold / max(warm, 1e-9):.1f} "
                     f"| {changed:.0f} | {cold / max(changed, 1e-9):.1f} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--workpiece", default="flat")
    ap.add_argument("--changed", default="saddle,s_curve",
                    help="the parts the operator changes between, in turn")
    ap.add_argument("--teach", type=float, default=3.0, help="s per session")
    ap.add_argument("--pause", type=float, default=1.0, help="s from done to the next start")
    ap.add_argument("--setup", type=float, default=3.0,
                    help="s from choosing the part to the start")
    ap.add_argument("--no-write", action="store_true", help="print only")
    args = ap.parse_args()
    timing = {"teach_s": args.teach, "pause_s": args.pause}
    cold = measure(False, args.runs, (args.workpiece,), setup_s=None, **timing)
    warm = measure(True, args.runs, (args.workpiece,), setup_s=None, **timing)
    parts = tuple(args.changed.split(","))
    changed = measure(True, args.runs, parts, setup_s=args.setup, **timing)
    print(f"simulated {args.workpiece}, medians of {args.runs} sessions over REST (ms), "
          f"{args.teach:g} s sessions, {args.pause:g} s apart")
    print(f"{'':<34} {'per-session spawn':>18} {'spare':>8} {'ratio':>6} "
          f"{'part changed':>13} {'ratio':>6}")
    for key, title in ROWS:
        print(f"{title:<34} {cold[key]:>18.0f} {warm[key]:>8.0f} "
              f"{cold[key] / max(warm[key], 1e-9):>6.1f} {changed[key]:>13.0f} "
              f"{cold[key] / max(changed[key], 1e-9):>6.1f}")
    doc = {"workpiece": args.workpiece, "runs": args.runs, "cores": os.cpu_count(),
           "setup_s": args.setup, "changed_parts": ", ".join(parts), **timing,
           "cold": cold, "warm": warm, "changed": changed}
    if not args.no_write:
        publish("start", doc, table(doc))


if __name__ == "__main__":
    main()
