"""A shift of mixed load against ``seamteach serve`` (a real server process): rounds of a
teaching session (stopped early, or run to its end and saved) and a few hundred mixed
requests from 4 clients — status, live image, save, read, export preview and download,
compare, delete, bad input — with the server's resident memory after each round.

Prints the RSS per round, the growth from the first quarter to the end (MB per round)
and the threads and open files — of the server as it runs, and of the same server with
glibc's allocator left alone (``bench/_untuned_serve.py``: the baseline, same run, same
load) — and writes ``bench/results/soak.json`` and the docs' sentence on it.

    python bench/soak.py [--rounds 40] [--requests 300]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx
import numpy as np
import psutil
from _provenance import provenance
from _readme import write_block

from core.formats.atomic import atomic_write_text

ROOT = Path(__file__).resolve().parents[1]
RESULTS = Path(__file__).parent / "results" / "soak.json"
BEGIN, END = "<!-- soak:begin -->", "<!-- soak:end -->"


def summary(rss_mb: list[float]) -> dict[str, float]:
    """The medians of the first and the last quarter of the rounds (MB: one round's RSS
    is noisy, ±100 MB), the most, and the growth after the first quarter as the slope of
    a least-squares line (MB a round)."""
    q = max(1, len(rss_mb) // 4)
    later = np.asarray(rss_mb[q:], float)
    slope = float(np.polyfit(np.arange(len(later)), later, 1)[0]) if len(later) > 1 else 0.0
    return {"first_quarter_mb": float(np.median(rss_mb[:q])),
            "last_quarter_mb": float(np.median(rss_mb[-q:])), "max_mb": float(max(rss_mb)),
            "slope_mb_per_round": slope}


def paragraph(doc: dict) -> str:
    """The docs' sentence on the soak, from its results (generated, never typed)."""
    def run(r: dict) -> str:
        s = summary(r["rss_mb"])
        return (f"{s['first_quarter_mb']:.0f} MB in the first quarter of the rounds, "
                f"{s['last_quarter_mb']:.0f} MB in the last (medians), at most "
                f"{s['max_mb']:.0f} MB, {s['slope_mb_per_round']:+.1f} MB a round")

    t, b = doc["tuned"], doc["baseline"]
    return (f"A shift of {t['rounds']} rounds (each a teaching session and "
            f"{t['requests_per_round']} mixed requests from 4 clients; `bench/soak.py`, "
            f"`bench/results/soak.json`): the server's memory {run(t)}, "
            f"{t['error_count']} errors; with glibc's allocator left alone (the baseline, "
            f"same run) {run(b)}.")


def write_readme(doc: dict) -> None:
    write_block(BEGIN, END, paragraph(doc), indent="  ")  # (in a list item)


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _doc(n: int, dx: float) -> dict:
    y = np.arange(n) * 0.5
    return {"format": "seamteach-path/1", "points": [
        {"p": [float(3 * np.sin(v / 20) + dx), float(v), 0.0], "n": [0.0, 0.0, 1.0]}
        for v in y]}


def start_server(data: Path, extra_env: dict[str, str] | None = None, *,
                 untuned: bool = False) -> tuple[subprocess.Popen, str]:
    port = free_port()
    env = {**os.environ, "SEAMTEACH_PREVIEW": "true", "PYTHONPATH": str(ROOT),
           **(extra_env or {})}
    entry = [str(Path(__file__).with_name("_untuned_serve.py"))] if untuned else \
        ["-m", "backend.cli"]
    proc = subprocess.Popen([sys.executable, *entry, "serve", "--port",
                             str(port), "--data", str(data)], env=env, cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 600
    while time.monotonic() < deadline:
        try:  # up, and its vision kernels prepared (a start is a 503 until then)
            r = httpx.get(f"{url}/api/status", timeout=1)
            if r.status_code == 200 and r.json()["kernels"]["state"] != "preparing":
                return proc, url
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    proc.kill()
    raise RuntimeError("the server did not start")


def _requests(url: str, n: int, seed: int, errors: list[str]) -> None:
    rng = random.Random(seed)
    with httpx.Client(base_url=url, timeout=120) as c:
        mine: list[int] = []
        for k in range(n):
            pick = rng.random()
            try:
                if pick < 0.25:
                    r = c.get("/api/status")
                elif pick < 0.40:
                    r = c.get(f"/api/live/{rng.choice(['led', 'laser'])}.png")
                    if r.status_code == 503:
                        continue
                elif pick < 0.50:
                    r = c.post("/api/paths", json={"name": f"s{seed}-{k}-{rng.random()}",
                                                   "document": _doc(rng.randint(50, 2000),
                                                                    rng.random())})
                    if r.status_code == 201:
                        mine.append(r.json()["id"])
                elif pick < 0.60 and mine:
                    r = c.get(f"/api/paths/{rng.choice(mine)}")
                elif pick < 0.70 and mine:
                    r = c.get(f"/api/paths/{rng.choice(mine)}/export/preview",
                              params={"format": rng.choice(["abb", "kuka", "gcode"])})
                elif pick < 0.78 and mine:
                    r = c.get(f"/api/paths/{rng.choice(mine)}/export",
                              params={"format": rng.choice(["fanuc", "urscript", "csv"])})
                elif pick < 0.84 and len(mine) >= 2:
                    a, b = rng.sample(mine, 2)
                    r = c.post("/api/paths/compare", json={"reference": a, "other": b})
                    if r.status_code == 429:
                        continue
                elif pick < 0.92 and mine:
                    r = c.delete(f"/api/paths/{mine.pop(rng.randrange(len(mine)))}")
                else:
                    r = c.post("/api/paths", content=b'{"name": "", "document": {"x": [1e400]}}',
                               headers={"Content-Type": "application/json"})
                    if r.status_code != 422:
                        errors.append(f"bad input: {r.status_code}")
                    continue
                if r.status_code >= 500:
                    errors.append(f"{r.request.method} {r.request.url.path}: {r.status_code}")
            except httpx.HTTPError as exc:
                errors.append(f"{type(exc).__name__}")
        for pid in mine:
            c.delete(f"/api/paths/{pid}")


def _session(url: str, round_: int, errors: list[str]) -> None:
    with httpx.Client(base_url=url, timeout=120) as c:
        r = c.post("/api/teach/start", json={"source": {
            "kind": "simulated", "workpiece": ["flat", "s_curve", "saddle"][round_ % 3]}})
        if r.status_code != 202 and r.status_code != 200:
            errors.append(f"start: {r.status_code} {r.text[:100]}")
            return
        if round_ % 2:
            time.sleep(1.0)
            c.post("/api/teach/stop")
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            s = c.get("/api/status").json()
            if s["state"] in ("done", "error", "stopped", "idle"):
                break
            time.sleep(0.2)
        if s["state"] == "done":
            saved = c.post("/api/paths", json={"name": f"taught {round_}"})
            if saved.status_code == 201:
                c.delete(f"/api/paths/{saved.json()['id']}")


def soak(url: str, pid: int, rounds: int, requests: int) -> dict:
    proc = psutil.Process(pid)
    rss, threads, fds, errors = [], [], [], []
    for round_ in range(rounds):
        workers = [threading.Thread(target=_session, args=(url, round_, errors))]
        workers += [threading.Thread(target=_requests,
                                     args=(url, requests // 4, 1000 * round_ + k, errors))
                    for k in range(4)]
        for w in workers:
            w.start()
        for w in workers:
            w.join()
        rss.append(proc.memory_info().rss / 2**20)
        threads.append(proc.num_threads())
        fds.append(proc.num_fds())
        print(f"round {round_ + 1:>3}: RSS {rss[-1]:7.1f} MB, threads {threads[-1]}, "
              f"fds {fds[-1]}, errors {len(errors)}", flush=True)
    return {"rounds": rounds, "requests_per_round": requests, "rss_mb": rss,
            "threads": threads, "fds": fds, "errors": errors[:20],
            "error_count": len(errors), **summary(rss)}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=40)
    ap.add_argument("--requests", type=int, default=300)
    ap.add_argument("--env", action="append", default=[],
                    help="NAME=VALUE for the server's environment (e.g. MALLOC_ARENA_MAX=2)")
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args()
    extra = dict(e.split("=", 1) for e in args.env)
    doc: dict = {"env": extra}
    for name, untuned in (("tuned", False), ("baseline", True)):
        print(f"-- {name}", flush=True)
        with tempfile.TemporaryDirectory() as tmp:
            proc, url = start_server(Path(tmp), extra, untuned=untuned)
            try:
                doc[name] = soak(url, proc.pid, args.rounds, args.requests)
            finally:
                proc.terminate()
                proc.wait(30)
    for name in ("tuned", "baseline"):
        r = doc[name]
        print(f"{name:<9} RSS median {r['first_quarter_mb']:.0f} MB in the first quarter, "
              f"{r['last_quarter_mb']:.0f} in the last, max {r['max_mb']:.0f}: "
              f"{r['slope_mb_per_round']:+.2f} MB a round; {r['error_count']} errors, "
              f"threads {min(r['threads'])}-{max(r['threads'])}, fds "
              f"{min(r['fds'])}-{max(r['fds'])}")
    print(f"last-quarter RSS ratio tuned/baseline: "
          f"{doc['tuned']['last_quarter_mb'] / doc['baseline']['last_quarter_mb']:.2f}")
    args.out.parent.mkdir(exist_ok=True)
    atomic_write_text(args.out, json.dumps({**doc, "provenance": provenance(whole=True)}, indent=1)
                      + "\n")
    if args.out == RESULTS:
        write_readme(doc)


if __name__ == "__main__":
    main()
