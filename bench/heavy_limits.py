"""The red-team probes of the heavy requests, measured: what each costs the server, and
what is left running once its client has given up.

A real uvicorn server in this process (its heavy work in worker processes: the CPU and
memory measured are the workers', sampled every 50 ms with psutil):

- the program check of a 3000-point KUKA program on a kr16_2 that cannot reach all of the
  part (its placement search runs: the red-team's heavy case): in full (the baseline,
  same run, after a warm-up), and a client that gives up a third of that (at most 2 s)
  after a worker took it up — the CPU spent after it left and how long until the worker
  was gone;
- four of its exports (the check runs first) at once from one client: their answers;
- PDF reports of a path with 4000 stretches out of window and of a 200 000-point path:
  time and the worker's peak memory; the 200 000-point one left the same way: CPU after,
  and whether the same client's next heavy request is admitted.

Prints the table and writes ``bench/results/heavy_limits.json`` and the table in
docs/security.md.

    python bench/heavy_limits.py
"""

from __future__ import annotations

import socket
import tempfile
import threading
import time
from pathlib import Path

import httpx
import numpy as np
import psutil
from _readme import publish
from _server import serve

from backend.runtime.offload import MEMORY_LIMIT_MB, OVERALL, PER_CLIENT, TIME_LIMIT_S
from backend.settings import Settings

BEGIN, END = "<!-- heavy-limits:begin -->", "<!-- heavy-limits:end -->"
#: the part placed where the kr16_2 cannot reach all of it: the check searches placements
#: (the red-team's heavy case: ~30 s of CPU)
KR16_CELL = {"work_object": {"pose": {"position_mm": [1300.0, -700.0, 0.0]}},
             "tool": {"tcp": {"position_mm": [0.0, 0.0, 150.0]}},
             "robot": {"model": "kr16_2"}}
INLINE = {"thickness_mm": 1.0, "gap_max_mm": 0.05, "step_max_mm": 0.3}


def _wavy(n: int, step: float = 0.5) -> dict:
    y = np.arange(n) * step
    return {"format": "seamteach-path/1", "points": [
        {"p": [float(5 * np.sin(v / 50)), float(v), 0.0], "n": [0.0, 0.0, 1.0]} for v in y]}


def _comb(stretches: int) -> dict:
    """A seam 0.1 mm between points: ``stretches`` blocks of 4 points over the gap limit."""
    width = ([0.01] * 6 + [0.09] * 4) * stretches + [0.01] * 6
    return {"format": "seamteach-path/1", "points": [
        {"p": [0.0, round(i * 0.1, 6), 0.0], "n": [0.0, 0.0, 1.0], "width_mm": w,
         "confidence": 0.95, "step_mm": 0.0} for i, w in enumerate(width)]}


class Watch:
    """Samples the busy workers' CPU (s) and resident memory (MiB) every 50 ms."""

    def __init__(self, workers) -> None:
        self.workers, self.cpu, self.peak_mb = workers, {}, 0.0
        #: each worker's CPU when the watch began (what it spent before is not counted)
        self.base: dict[int, float] = {}
        for proc in workers.processes:
            try:
                t = psutil.Process(proc.pid).cpu_times()
                self.base[proc.pid] = t.user + t.system
            except (psutil.NoSuchProcess, TypeError):
                pass
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            for proc in self.workers.processes:
                try:
                    p = psutil.Process(proc.pid)
                    t = p.cpu_times()
                    self.cpu[proc.pid] = t.user + t.system
                    self.peak_mb = max(self.peak_mb, p.memory_info().rss / 2**20)
                except (psutil.NoSuchProcess, TypeError):
                    pass
            self._stop.wait(0.05)

    def total_cpu(self) -> float:
        """The workers' CPU since the watch began (s)."""
        return sum(v - self.base.get(pid, 0.0) for pid, v in self.cpu.items())

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()


def _timed(url: str, method: str, path: str, *, address: str = "127.0.0.1",
           timeout: float = 900, **kw) -> tuple[int | None, float]:
    """(status or None if the client gave up after ``timeout`` s, seconds)."""
    t0 = time.perf_counter()
    with httpx.Client(base_url=url, timeout=timeout,
                      transport=httpx.HTTPTransport(local_address=address)) as c:
        try:
            status: int | None = c.request(method, path, **kw).status_code
        except httpx.TimeoutException:
            status = None
    return status, time.perf_counter() - t0


def _idle(workers, limits, deadline_s: float = 60.0) -> float:
    """Seconds until no worker is busy and no request holds a slot."""
    t0 = time.perf_counter()
    while (workers.busy or limits.running) and time.perf_counter() - t0 < deadline_s:
        time.sleep(0.01)
    return time.perf_counter() - t0


def _leave(url: str, path: str, params: dict, workers, after_s: float) -> bool:
    """A raw request whose client leaves ``after_s`` after a worker took it up (an event,
    not the request's own speed); True when it left before any answer."""
    from urllib.parse import urlencode, urlsplit

    u = urlsplit(url)
    sock = socket.create_connection((u.hostname, u.port), timeout=60)
    try:
        sock.sendall(f"GET {path}?{urlencode(params)} HTTP/1.1\r\nHost: {u.hostname}:"
                     f"{u.port}\r\nConnection: close\r\n\r\n".encode())
        deadline = time.monotonic() + 60
        while not workers.busy and time.monotonic() < deadline:
            time.sleep(0.005)
        time.sleep(after_s)
        sock.setblocking(False)
        try:
            return not sock.recv(1, socket.MSG_PEEK)
        except BlockingIOError:
            return True
    finally:
        sock.close()


def _left(url: str, srv, path: str, give_up_s: float, **kw) -> dict:
    """A client gives up ``give_up_s`` after its request started running: the workers'
    CPU after it left, and the seconds until the work was stopped."""
    workers, limits = srv.app.state.workers, srv.app.state.heavy
    watch = Watch(workers)
    left = _leave(url, path, kw.get("params", {}), workers, give_up_s)
    at_leave = watch.total_cpu()
    status = None if left else 200
    stopped_s = _idle(workers, limits)
    time.sleep(0.2)
    watch.stop()
    return {"status": status, "after_s": give_up_s,
            "cpu_after_leaving_s": watch.total_cpu() - at_leave,
            "stopped_after_s": stopped_s, "outcome": workers.last[3]}


def _full(url: str, srv, path: str, **kw) -> dict:
    watch = Watch(srv.app.state.workers)
    before = watch.total_cpu()
    status, took = _timed(url, "GET", path, **kw)
    time.sleep(0.1)
    watch.stop()
    return {"status": status, "wall_s": took, "cpu_s": watch.total_cpu() - before,
            "peak_mb": watch.peak_mb}


def table(doc: dict) -> str:
    """The docs' table, from the results (generated, never typed)."""
    e, four, c, big = doc["export_check"], doc["four_at_once"], doc["comb"], doc["big"]
    lim = doc["limits"]
    rows = [
        ("program check (KUKA) of a 3000-point path on a kr16_2 that cannot reach all of "
         "it (its placement search runs)",
         f"{lim['per_client']} per client, {lim['overall']} in all",
         f"{e['full']['wall_s']:.1f} s, {e['full']['cpu_s']:.1f} s CPU in full (the "
         f"baseline); a client gone {e['left']['after_s']:.1f} s into it: "
         f"{e['left']['cpu_after_leaving_s']:.2f} s CPU after it left, stopped "
         f"{e['left']['stopped_after_s']:.2f} s after"),
        ("its export (the check runs first), four at once from one client",
         "429 beyond the client's one",
         ", ".join(f"{n}× {k}" for k, n in sorted(four.items()))),
        (f"PDF report, {c['stretches']} stretches out of window",
         "100 listed, 200 spans drawn, the rest summarised",
         f"{c['wall_s']:.1f} s, worker peak {c['peak_mb']:.0f} MiB"),
        (f"PDF report, {big['points']:,}-point path", f"{lim['memory_mb']} MiB, "
         f"{lim['time_s']:.0f} s per request; 4000 points drawn a line",
         f"{big['full']['wall_s']:.1f} s, worker peak {big['full']['peak_mb']:.0f} MiB"),
        (f"the same, the client gone {big['left']['after_s']:.1f} s into it",
         "stopped when the client leaves",
         f"{big['left']['cpu_after_leaving_s']:.2f} s CPU after, stopped "
         f"{big['left']['stopped_after_s']:.2f} s after; its next request: "
         f"{big['next_status']}"),
    ]
    lines = [f"`bench/heavy_limits.py` on a real uvicorn server ({doc['cores']} cores; the "
             "workers' CPU and memory sampled every 50 ms; `bench/results/heavy_limits.json`"
             "):", "", "| request | limit | measured |", "|---|---|---|"]
    lines += [f"| {a} | {b} | {m} |" for a, b, m in rows]
    return "\n".join(lines)


def main() -> None:
    import os

    with tempfile.TemporaryDirectory() as tmp:
        server, thread, url = serve(Settings(data_dir=Path(tmp), viser_enabled=False,
                                             preview=False))
        srv = server  # (its app: the workers and the limits)
        with httpx.Client(base_url=url, timeout=600) as api:
            assert api.put("/api/cell", json=KR16_CELL).status_code == 200
            long = api.post("/api/paths", json={"name": "long", "document": _wavy(3000)}
                            ).json()["id"]
            comb = api.post("/api/paths", json={"name": "comb", "document": _comb(4000)}
                            ).json()["id"]
            big = api.post("/api/paths", json={"name": "big", "document": _wavy(200_000)}
                           ).json()["id"]
        srv.app.state.workers.warm(OVERALL)
        export = f"/api/paths/{long}/export"
        _timed(url, "GET", export, params={"format": "kuka"})  # (the model loaded, warm)
        check = f"{export}/check"  # (the check with its placement search: the heavy one)
        full = _full(url, srv, check, params={"format": "kuka"})
        left = _left(url, srv, check, min(2.0, full["wall_s"] / 3), params={"format": "kuka"})
        answers: list[int | None] = []
        threads = [threading.Thread(target=lambda: answers.append(_timed(
            url, "GET", export, params={"format": "kuka"})[0])) for _ in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        four: dict[str, int] = {}
        for a in answers:
            four[str(a)] = four.get(str(a), 0) + 1
        report = {"format": "pdf", **INLINE}
        comb_pdf = _full(url, srv, f"/api/paths/{comb}/report", params=report)
        big_pdf = _full(url, srv, f"/api/paths/{big}/report", params=report)
        big_left = _left(url, srv, f"/api/paths/{big}/report",
                         min(2.0, big_pdf["wall_s"] / 3), params=report)
        next_status, _ = _timed(url, "GET", f"/api/paths/{long}/export/check",
                                params={"format": "kuka"})
        server.should_exit = True
        thread.join(10)
    doc = {"cores": os.cpu_count(),
           "limits": {"per_client": PER_CLIENT, "overall": OVERALL,
                      "memory_mb": MEMORY_LIMIT_MB, "time_s": TIME_LIMIT_S},
           "export_check": {"points": 3000, "full": full, "left": left},
           "four_at_once": four,
           "comb": {"stretches": 4000, **comb_pdf},
           "big": {"points": 200_000, "full": big_pdf, "left": big_left,
                   "next_status": next_status}}
    print(table(doc))
    ratio = left["cpu_after_leaving_s"] / max(full["cpu_s"], 1e-9)
    print(f"\nCPU after the client left / the full request's CPU: {ratio:.3f}")
    doc["ratio_left_to_full_cpu"] = ratio
    publish("heavy_limits", doc, table(doc), indent="  ")  # (in a list item)


if __name__ == "__main__":
    main()
