"""/api/health latency while heavy requests run, against the same server idle.

A real uvicorn server; three clients at once: a compare of two 20 000-point paths, a save
of a 100 000-point document and a KUKA export of a 20 000-point path, while a fourth polls
/api/health. Prints the median and worst health latency (ms) idle and under load, their
ratio, and how long each heavy request took.

Writes ``bench/results/api_heavy.json`` and the docs' table from it.

    python bench/api_heavy.py
"""

from __future__ import annotations

import os
import statistics
import tempfile
import threading
import time
from pathlib import Path

import httpx
import numpy as np
from _readme import publish
from _server import serve

from backend.settings import Settings


def _wavy(n: int, step: float = 1.0, dx: float = 0.0) -> dict:
    y = np.arange(n) * step
    return {"format": "seamteach-path/1", "points": [
        {"p": [float(5 * np.sin(v / 50) + dx), float(v), 0.0], "n": [0.0, 0.0, 1.0]}
        for v in y]}


def _poll(url: str, stop: threading.Event, out: list[float]) -> None:
    with httpx.Client(base_url=url, timeout=30) as c:
        while not stop.is_set():
            t0 = time.perf_counter()
            c.get("/api/health")
            out.append((time.perf_counter() - t0) * 1e3)
            time.sleep(0.02)


BEGIN, END = "<!-- api-heavy:begin -->", "<!-- api-heavy:end -->"


def table(doc: dict) -> str:
    """The docs' table, from the results (generated, never typed)."""
    lines = [f"`bench/api_heavy.py`: `/api/health` every 20 ms on a real uvicorn server "
             f"({doc['cores']} cores), idle and while three clients at once compare two "
             "20 000-point paths, save a 100 000-point document and export a 20 000-point "
             "path to KUKA (`bench/results/api_heavy.json`).", "",
             "| health latency | median ms | worst ms | samples |", "|---|---|---|---|"]
    for key, title in (("idle", "idle (baseline)"), ("loaded", "under the heavy requests")):
        h = doc[key]
        lines.append(f"| {title} | {h['median_ms']:.1f} | {h['worst_ms']:.1f} | "
                     f"{h['samples']} |")
    lines += ["", f"Ratio under load / idle (median): {doc['ratio']:.1f}; the heavy requests "
              "took " + ", ".join(f"{k} {v:.2f} s" for k, v in doc["took_s"].items()) + "."]
    return "\n".join(lines)


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        server, thread, url = serve(Settings(data_dir=Path(tmp), viser_enabled=False,
                                               preview=False))
        with httpx.Client(base_url=url, timeout=300) as api:
            a = api.post("/api/paths", json={"name": "a", "document": _wavy(20000)}).json()
            b = api.post("/api/paths", json={"name": "b",
                                             "document": _wavy(20000, dx=0.2)}).json()
        big = _wavy(100_000, step=0.5)
        idle: list[float] = []
        stop = threading.Event()
        poller = threading.Thread(target=_poll, args=(url, stop, idle))
        poller.start()
        time.sleep(3)
        stop.set()
        poller.join()
        heavy = {"compare 20k×20k": lambda c: c.post("/api/paths/compare", json={
                     "reference": a["id"], "other": b["id"]}),
                 "save 100k points": lambda c: c.post("/api/paths", json={
                     "name": "big", "document": big}),
                 "export 20k (kuka)": lambda c: c.get(f"/api/paths/{a['id']}/export",
                                                      params={"format": "kuka"})}
        took: dict[str, float] = {}

        def run(name: str) -> None:
            # (each client its own address: one heavy request at a time per client)
            address = f"127.0.0.{2 + list(heavy).index(name)}"
            with httpx.Client(base_url=url, timeout=600,
                              transport=httpx.HTTPTransport(local_address=address)) as c:
                t0 = time.perf_counter()
                r = heavy[name](c)
                took[name] = time.perf_counter() - t0
                assert r.status_code < 300, (name, r.status_code, r.text[:200])

        loaded: list[float] = []
        stop = threading.Event()
        poller = threading.Thread(target=_poll, args=(url, stop, loaded))
        poller.start()
        workers = [threading.Thread(target=run, args=(n,)) for n in heavy]
        for w in workers:
            w.start()
        for w in workers:
            w.join()
        stop.set()
        poller.join()
        server.should_exit = True
        thread.join(10)
    print(f"{'health latency':24s} {'median ms':>10s} {'worst ms':>10s} {'samples':>8s}")
    for name, v in (("idle (baseline)", idle), ("under the heavy requests", loaded)):
        print(f"{name:24s} {statistics.median(v):10.1f} {max(v):10.1f} {len(v):8d}")
    ratio = statistics.median(loaded) / statistics.median(idle)
    print(f"ratio under load / idle (median): {ratio:.1f}")
    for name, s in took.items():
        print(f"{name:24s} took {s:6.2f} s")
    doc = {"cores": os.cpu_count(), "ratio": ratio, "took_s": took,
           **{key: {"median_ms": statistics.median(v), "worst_ms": max(v),
                    "samples": len(v)} for key, v in (("idle", idle), ("loaded", loaded))}}
    publish("api_heavy", doc, table(doc))


if __name__ == "__main__":
    main()
