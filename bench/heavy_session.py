"""A live session's frame rate while anonymous clients compare large paths.

A real uvicorn server in this process; a closed-loop session paced at 30 fps on 'flat',
run twice: alone (the baseline, same run) and while two clients (two addresses) compare
two 100 000-point paths back to back (heavy work: in a low-priority process of its own,
backend/runtime/offload.py). Prints the frame rates, their ratio to the session alone, and writes
``bench/results/heavy_session.json`` and the docs' sentence on it.

    python bench/heavy_session.py [--points 100000] [--runs 2]
"""

from __future__ import annotations

import argparse
import multiprocessing
import statistics
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np
from _readme import publish
from _server import serve, session

from backend.settings import Settings

BEGIN, END = "<!-- heavy-session:begin -->", "<!-- heavy-session:end -->"


def paragraph(doc: dict) -> str:
    """The docs' sentence on it, from the results (generated, never typed)."""
    m = doc["median_fps"]
    return (f"A live session (paced at 30 fps) ran at {m['alone']:.1f} frames/s alone and "
            f"{m['apart']:.1f} ({doc['ratio_apart']:.0%}) while two clients compared two "
            f"{doc['points']:,}-point paths back to back (median of {doc['runs']} runs each, "
            "`bench/heavy_session.py`, `bench/results/heavy_session.json`).")


def _wavy(n: int, dx: float = 0.0) -> dict:
    y = np.arange(n) * 0.5
    return {"format": "seamteach-path/1", "points": [
        {"p": [float(5 * np.sin(v / 50) + dx), float(v), 0.0], "n": [0.0, 0.0, 1.0]}
        for v in y]}


def _comparer(url: str, body: dict, stop, counts, address: str) -> None:
    # (each client its own address: one heavy request at a time per client; at the lowest
    # priority: clients are other machines, here they share the server's two cores)
    import os

    os.nice(19)
    with httpx.Client(base_url=url, timeout=600,
                      transport=httpx.HTTPTransport(local_address=address)) as c:
        while not stop.is_set():
            r = c.post("/api/paths/compare", json=body)
            counts.put(r.status_code)
            if r.status_code == 429:
                time.sleep(float(r.headers.get("Retry-After", "1")))


def _run(url: str, body: dict | None, clients: int) -> tuple[float, dict[int, int]]:
    ctx = multiprocessing.get_context("spawn")
    stop, counts = ctx.Event(), ctx.Queue()
    procs = [ctx.Process(target=_comparer, args=(url, body, stop, counts, f"127.0.0.{i + 2}"))
             for i in range(clients if body else 0)]
    for p in procs:
        p.start()
    if procs:
        time.sleep(3.0)  # the comparisons are under way
    fps = session(url, "flat")["fps"]
    stop.set()
    for p in procs:
        p.join(600)
    seen: dict[int, int] = {}
    while not counts.empty():
        code = counts.get()
        seen[code] = seen.get(code, 0) + 1
    return float(fps), seen


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=int, default=100_000)
    ap.add_argument("--runs", type=int, default=2)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        server, thread, url = serve(Settings(data_dir=Path(tmp), viser_enabled=False,
                                             preview=False))
        with httpx.Client(base_url=url, timeout=600) as api:
            a = api.post("/api/paths", json={"name": "a", "document": _wavy(args.points)})
            b = api.post("/api/paths", json={"name": "b",
                                             "document": _wavy(args.points, dx=0.2)})
        body = {"reference": a.json()["id"], "other": b.json()["id"]}
        rates: dict[str, list[float]] = {"alone": [], "apart": []}
        codes: dict[str, dict[int, int]] = {"apart": {}}
        for _ in range(args.runs):
            rates["alone"].append(_run(url, None, 0)[0])
            fps, seen = _run(url, body, 2)
            rates["apart"].append(fps)
            for k, v in seen.items():
                codes["apart"][k] = codes["apart"].get(k, 0) + v
        server.should_exit = True
        thread.join(10)
    med = {k: statistics.median(v) for k, v in rates.items()}
    print(f"closed-loop session on 'flat' (paced at 30 fps), 2 clients comparing two "
          f"{args.points}-point paths back to back; median of {args.runs} runs")
    print(f"{'':<16} {'frames/s':>9} {'ratio':>6}  responses")
    for k in rates:
        print(f"{k:<16} {med[k]:>9.1f} {med[k] / med['alone']:>6.2f}  {codes.get(k, '')}")
    doc = {"points": args.points, "runs": args.runs, "fps": rates,
           "median_fps": med, "ratio_apart": med["apart"] / med["alone"],
           "responses": {k: {str(c): n for c, n in v.items()} for k, v in codes.items()}}
    publish("heavy_session", doc, paragraph(doc), indent="  ")  # (in a list item)


if __name__ == "__main__":
    main()
