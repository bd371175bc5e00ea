"""A first run: how long a fresh install prepares its vision kernels, and whether its
first session's first point then comes as fast as that of a server whose kernels were
cached (the baseline, same run).

Per run: ``seamteach serve`` with an empty kernel cache (``NUMBA_CACHE_DIR``); its
preparation time (start to ``kernels.state == "ready"``, the API answering throughout:
the slowest ``/api/health`` meanwhile); its first session's start → first point; then a
server on the now full cache, the same. Medians of ``--runs`` runs; prints them and their
ratio, writes ``bench/results/first_run.json`` and the README's sentence.

    python bench/first_run.py [--runs 2]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx
from _readme import publish
from _server import free_port

BEGIN, END = "<!-- first-run:begin -->", "<!-- first-run:end -->"
#: the start the console offers first (the server's default part, prepared in its spare
#: sensor process at start-up: the first point measures the kernels, not a twin's build)
START = {"source": {"kind": "simulated", "workpiece": "saddle"}}
ROOT = Path(__file__).resolve().parents[1]


def _serve(data: Path, cache: Path) -> tuple[subprocess.Popen, str]:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "SEAMTEACH_PREVIEW": "false",
           "SEAMTEACH_DATABASE_URL": f"sqlite:///{data / 'db.sqlite'}"}
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "backend.cli", "serve", "--port", str(port),
                             "--viser-port", str(free_port()), "--data", str(data)],
                            env=env, cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        try:
            if httpx.get(f"{url}/api/health", timeout=2).status_code == 200:
                return proc, url
        except httpx.HTTPError:
            time.sleep(0.1)
    proc.kill()
    raise RuntimeError("the server did not start")


def _end(proc: subprocess.Popen) -> None:
    proc.terminate()
    try:
        proc.wait(30)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def _one(data: Path, cache: Path) -> dict:
    """One server: its preparation (s, the slowest health answer meanwhile, ms) and its
    first session's first point (s)."""
    t0 = time.perf_counter()
    proc, url = _serve(data, cache)
    try:
        worst = 0.0
        with httpx.Client(base_url=url, timeout=30) as c:
            while c.get("/api/status").json()["kernels"]["state"] == "preparing":
                h0 = time.perf_counter()
                c.get("/api/health")
                worst = max(worst, (time.perf_counter() - h0) * 1e3)
                time.sleep(0.2)
            prepared = time.perf_counter() - t0
            kernels = c.get("/api/status").json()["kernels"]
            s0 = time.perf_counter()
            assert c.post("/api/teach/start", json=START).status_code == 202
            while c.get("/api/status").json()["raw_points"] == 0:
                time.sleep(0.01)
            first = time.perf_counter() - s0
            c.post("/api/teach/stop")
    finally:
        _end(proc)
    return {"prepared_s": prepared, "worst_health_ms": worst, "first_point_s": first,
            "kernels": kernels["total"]}


def paragraph(doc: dict) -> str:
    """The README's sentence, from the results (generated, never typed)."""
    c, w = doc["median"]["cold"], doc["median"]["warm"]
    return (f"A first run (`bench/first_run.py`, {doc['cores']} cores, median of "
            f"{doc['runs']} runs) prepared its {doc['kernels']} vision kernels in "
            f"{c['prepared_s']:.0f} s (the API answering meanwhile within "
            f"{c['worst_health_ms']:.0f} ms); its first session's first point then came "
            f"{c['first_point_s']:.2f} s after Start, against {w['first_point_s']:.2f} s on "
            f"a server whose kernels were cached (ratio {doc['ratio']:.2f}; that server "
            f"was ready in {w['prepared_s']:.1f} s).")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=2)
    args = ap.parse_args()
    rows: dict[str, list[dict]] = {"cold": [], "warm": []}
    for _ in range(args.runs):
        with tempfile.TemporaryDirectory() as tmp:
            cache = Path(tmp) / "kernel-cache"
            for kind in ("cold", "warm"):
                (Path(tmp) / kind).mkdir()
                rows[kind].append(_one(Path(tmp) / kind, cache))
                print(kind, rows[kind][-1], flush=True)
    med = {k: {m: statistics.median(r[m] for r in v) for m in
               ("prepared_s", "worst_health_ms", "first_point_s")} for k, v in rows.items()}
    doc = {"cores": os.cpu_count(), "runs": args.runs, "rows": rows, "median": med,
           "kernels": rows["cold"][0]["kernels"],
           "ratio": med["cold"]["first_point_s"] / med["warm"]["first_point_s"]}
    print(f"{'':6s} {'prepared s':>11s} {'worst health ms':>16s} {'first point s':>14s}")
    for k in ("cold", "warm"):
        print(f"{k:6s} {med[k]['prepared_s']:11.1f} {med[k]['worst_health_ms']:16.0f} "
              f"{med[k]['first_point_s']:14.2f}")
    print(f"first point, cold / warm (median): {doc['ratio']:.2f}")
    publish("first_run", doc, paragraph(doc), whole=True)


if __name__ == "__main__":
    main()
