"""REST API under load while a teaching session runs: status and path-list requests per
second and their latency percentiles from N concurrent clients, printed with the
worker's frame rate — and, as the baseline measured in the same run, the worker's frame
rate without clients.

    python bench/api_load.py [--clients 20] [--workpiece flat]
"""

from __future__ import annotations

import argparse
import multiprocessing
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np
from _server import serve, session

from backend.settings import Settings


def _client(url: str, rate_hz: float, ready, stop, out) -> None:
    """One client process: a status and a list request ``rate_hz`` times a second (back
    to back when 0) until ``stop``; every request as (wall time it started, latency)."""
    latencies: dict[str, list[tuple[float, float]]] = {"/api/status": [], "/api/paths": []}
    failures: list[str] = []
    period = 1.0 / rate_hz if rate_hz > 0 else 0.0
    with httpx.Client(base_url=url, timeout=10) as c:
        c.get("/api/status")
        ready.put(1)
        next_t = time.perf_counter()
        while not stop.is_set():
            for path, lat in latencies.items():
                t, wall = time.perf_counter(), time.time()
                try:
                    c.get(path).raise_for_status()
                except httpx.HTTPError as exc:
                    failures.append(f"{path}: {type(exc).__name__} after "
                                    f"{time.perf_counter() - t:.1f} s")
                    continue
                lat.append((wall, time.perf_counter() - t))
            next_t = max(next_t + period, time.perf_counter() - period)
            stop.wait(max(next_t - time.perf_counter(), 0.0))
    out.put((latencies, failures))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clients", type=int, default=20)
    ap.add_argument("--workpiece", default="flat")
    ap.add_argument("--rate", type=float, default=5.0,
                    help="polls per second and client (a status and a list request each); "
                         "0: back to back")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        server, thread, url = serve(Settings(data_dir=Path(tmp), viser_enabled=False,
                                                     preview=False))
        with httpx.Client(base_url=url) as c:
            for k in range(30):
                c.post("/api/paths", json={"name": f"p{k}", "document": {
                    "format": "seamteach-path/1",
                    "points": [{"p": [0, y, 0], "n": [0, 0, 1]} for y in range(300)]}})
        alone = session(url, args.workpiece)
        ctx = multiprocessing.get_context("spawn")
        ready, stop, out = ctx.Queue(), ctx.Event(), ctx.Queue()
        procs = [ctx.Process(target=_client, args=(url, args.rate, ready, stop, out))
                 for _ in range(args.clients)]
        for p in procs:
            p.start()
        for _ in procs:  # every client is polling before the session starts
            ready.get(timeout=300)
        t0 = time.time()
        loaded = session(url, args.workpiece)
        t1 = time.time()
        stop.set()
        results = [out.get(timeout=60) for _ in procs]
        for p in procs:
            p.join(10)
        server.should_exit = True
        thread.join(10)
    seconds = t1 - t0
    latencies = {k: [lat for r, _ in results for wall, lat in r[k] if t0 <= wall <= t1]
                 for k in results[0][0]}
    failures = [f for _, fs in results for f in fs]
    print(f"{args.clients} client processes polling {args.rate:g}/s each during a closed-loop "
          f"session on '{args.workpiece}' (paced at 30 fps; the twin renders in its own "
          f"process), {seconds:.1f} s; requests counted inside the session")
    print(f"{'':<28} {'req/s':>8} {'p50 ms':>8} {'p99 ms':>8}")
    for path, lat in latencies.items():
        a = np.array(lat) * 1e3
        print(f"GET {path:<24} {len(a) / seconds:>8.0f} {np.median(a):>8.1f} "
              f"{np.percentile(a, 99):>8.1f}")
    print(f"failed requests: {len(failures)}" + (f" (first: {failures[0]})" if failures else ""))
    print(f"worker frames/s: {loaded['fps']:.1f} with clients, {alone['fps']:.1f} without "
          f"(baseline, same run); ratio {loaded['fps'] / alone['fps']:.2f}")


if __name__ == "__main__":
    main()
