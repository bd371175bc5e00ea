"""The console's cost to the teaching worker: worker frames/s of a closed-loop session
(paced at 30 fps, as on the rig) with 0, 1 and 3 browsers connected, against the same
session with no browser (the baseline, measured before and after in the same run).

Two kinds of client: real Chromium pages (headless, software WebGL — on this 2-core
machine the browsers' rendering competes with the server for the CPU, which a real
operator's browser on another machine or GPU does not), and bare websocket clients that
receive every message the console sends but render nothing (the server's own cost).

Then the operator's latencies in Chromium at 1440×900 (median of ``--repeat`` runs; a
click is the mouse pressed at the button, as an operator does):
click Start → the panel shows the session starting (Start disabled) and → the engine
running; click Stop → the engine stops (leaves "running") and → the session is done;
reload during a run → Stop visible and enabled (the page interactive), and a Stop clicked
right after the reload → the engine stops.

    python bench/console.py [--workpiece flat] [--clients 1,3] [--kinds chromium,socket]
                            [--repeat 5] [--skip-load]

Writes ``bench/results/console.json`` and the docs' tables from it.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import tempfile
import time
from pathlib import Path

import numpy as np
from _readme import publish
from _server import serve, session

from backend.settings import Settings

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader"]


def _socket_clients(url: str, count: int, ready, stop, out) -> None:
    """``count`` websocket clients in threads, each reading every message until
    ``stop``; reports the bytes received."""
    import threading

    import msgspec.msgpack
    import viser
    from viser import _messages
    from websockets.sync.client import connect

    received = [0] * count
    # viser counts a client as connected once it has reported its camera, as a browser does
    camera = msgspec.msgpack.encode(_messages.ViewerCameraMessage(
        wxyz=(1.0, 0.0, 0.0, 0.0), position=(0.09, -0.11, 0.09), fov=1.3, near=0.001,
        far=100.0, image_height=800, image_width=1280, look_at=(0.0, 0.0, 0.0),
        up_direction=(0.0, 0.0, 1.0)).as_serializable_dict())

    def run(k: int) -> None:
        with connect(url, subprotocols=[f"viser-v{viser.__version__}"],
                     max_size=None) as ws:
            ws.send(camera)
            ready.put(k)
            while not stop.is_set():
                try:
                    msg = ws.recv(timeout=0.2)
                except TimeoutError:
                    continue
                received[k] += len(msg)

    threads = [threading.Thread(target=run, args=(k,), daemon=True) for k in range(count)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    out.put(sum(received))


def _measure(url: str, console, workpiece: str) -> dict:
    console.refresh_s.clear()
    before = console.refreshes
    t0 = time.monotonic()
    st = session(url, workpiece)
    seconds = time.monotonic() - t0
    ms = np.array(console.refresh_s) * 1e3
    return {"fps": st["fps"], "frames": st["frames"], "dropped": st["dropped"],
            "vision_ms": st["timings_ms"].get("frame", float("nan")),
            "refresh_hz": (console.refreshes - before) / seconds,
            "refresh_ms": float(np.median(ms)) if ms.size else float("nan"),
            "refresh_p95": float(np.percentile(ms, 95)) if ms.size else float("nan")}


def _wait_clients(console, count: int) -> None:
    deadline = time.monotonic() + 60
    while len(console.server.get_clients()) != count:
        if time.monotonic() > deadline:
            raise RuntimeError(f"expected {count} clients, have "
                               f"{len(console.server.get_clients())}")
        time.sleep(0.05)
    time.sleep(2.0)  # the initial scene and panel have been sent


def _watch(console, until: set[str], t0: float, out: dict[str, float]) -> None:
    """Poll the engine's state (server side, every 5 ms) and note when it first is one
    of ``until`` or leaves "running"."""
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        _, st = console.actions.session()
        state = st.state if st is not None else "idle"
        now = time.monotonic()
        if state != "running" and "left running" not in out and "seen running" in out:
            out["left running"] = now - t0
        if state == "running":
            out.setdefault("seen running", now - t0)
        if state in until:
            out.setdefault(state, now - t0)
            return
        time.sleep(0.005)


def latencies(repeat: int, workpiece: str) -> dict[str, list[float]]:
    """The operator's latencies in the browser (s), ``repeat`` times each."""
    import threading

    from playwright.sync_api import sync_playwright

    found: dict[str, list[float]] = {k: [] for k in (
        "click Start → Start disabled", "click Start → running", "click Stop → engine stops",
        "click Stop → done", "click Stop → server has it", "server has it → engine stops",
        "reload → Stop enabled", "reload + Stop → engine stops")}
    with tempfile.TemporaryDirectory() as tmp, sync_playwright() as p:
        server, thread, url = serve(Settings(data_dir=Path(tmp), preview=True))
        console = server.app.state.console
        received: list[float] = []  # when the console's Stop reached the engine's API
        stop_engine = console.actions.stop

        def noting_stop() -> None:
            received.append(time.monotonic())
            stop_engine()

        console.actions.stop = noting_stop
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True,
                                    args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": 1440, "height": 900})
        page.goto(f"{url}/console/")
        start = page.get_by_role("button", name="Start teaching", exact=True)
        stop = page.get_by_role("button", name="Stop", exact=True)
        start.wait_for(timeout=60_000)

        def setup() -> None:  # (a reloaded page is a new panel: its own fields again)
            speed = page.get_by_role("textbox", name="Speed (mm/min)", exact=True)
            speed.fill("600")  # long runs: room for a reload while teaching
            speed.press("Enter")
            page.get_by_role("combobox", name="Workpiece", exact=True).click()
            page.get_by_role("option", name=workpiece, exact=True).click()
            deadline = time.monotonic() + 30
            while console.panel.teach.speed.value != 600.0 or console.panel.teach.workpiece.value \
                    != workpiece:
                if time.monotonic() > deadline:
                    raise RuntimeError("the fields did not arrive")
                time.sleep(0.05)

        def click(button) -> None:
            # as an operator clicks: the mouse at the button, no waiting for the page to
            # be idle (Playwright's click waits for two still animation frames first)
            box = button.bounding_box()
            page.mouse.click(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)

        setup()
        time.sleep(2.0)
        for k in range(repeat):
            for reload in (False, True):
                print(f"  run {k + 1}/{repeat}{' with a reload' if reload else ''}",
                      flush=True)
                out: dict[str, float] = {}
                t0 = time.monotonic()
                watcher = threading.Thread(target=_watch, args=(console, {"running"}, t0,
                                                                 out))
                watcher.start()
                click(start)
                while not start.is_disabled():
                    time.sleep(0.005)
                found["click Start → Start disabled"].append(time.monotonic() - t0)
                watcher.join()
                found["click Start → running"].append(out["running"])
                time.sleep(3.0)  # teaching
                if reload:
                    t1 = time.monotonic()
                    page.reload()
                    stop.wait_for(timeout=60_000)
                    while stop.is_disabled():
                        time.sleep(0.005)
                    found["reload → Stop enabled"].append(time.monotonic() - t1)
                out = {"seen running": 0.0}
                t0 = time.monotonic()
                watcher = threading.Thread(target=_watch, args=(console, {"done", "error"},
                                                                 t0, out))
                watcher.start()
                click(stop)
                watcher.join()
                if reload:
                    found["reload + Stop → engine stops"].append(out["left running"])
                else:
                    found["click Stop → engine stops"].append(out["left running"])
                    found["click Stop → done"].append(out["done"])
                    found["click Stop → server has it"].append(received[-1] - t0)
                    found["server has it → engine stops"].append(
                        out["left running"] - (received[-1] - t0))
                start.wait_for(timeout=60_000)
                while start.is_disabled():
                    time.sleep(0.01)
                if reload:
                    setup()
                time.sleep(1.0)
        browser.close()
        server.should_exit = True
        thread.join(10)
    return found


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workpiece", default="flat")
    ap.add_argument("--clients", default="1,3")
    ap.add_argument("--kinds", default="chromium,socket")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--skip-load", action="store_true",
                    help="only the operator's latencies")
    args = ap.parse_args()
    if args.skip_load:
        _print_latencies(latencies(args.repeat, "saddle"), args.repeat)
        return
    doc: dict = {"workpiece": args.workpiece, "cores": os.cpu_count(),
                 "repeat": args.repeat}
    counts = [int(c) for c in args.clients.split(",")]
    kinds = args.kinds.split(",")
    rows: list[tuple[str, int, dict]] = []
    with tempfile.TemporaryDirectory() as tmp:
        server, thread, url = serve(Settings(data_dir=Path(tmp), preview=False))
        console = server.app.state.console
        viser_url = f"{url}/console/"  # through the app's relay, as browsers see it
        session(url, args.workpiece)  # warm-up: compiled kernels, the twin's textures
        rows.append(("none (baseline)", 0, _measure(url, console, args.workpiece)))
        if "chromium" in kinds:
            from playwright.sync_api import sync_playwright

            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path=CHROMIUM, headless=True,
                                            args=CHROMIUM_ARGS)
                for n in counts:
                    pages = []
                    for _ in range(n):
                        page = browser.new_page(viewport={"width": 1280, "height": 800})
                        page.goto(viser_url)
                        page.get_by_role("button", name="Start teaching",
                                         exact=True).wait_for(timeout=60_000)
                        pages.append(page)
                    _wait_clients(console, n)
                    rows.append(("chromium pages", n, _measure(url, console, args.workpiece)))
                    for page in pages:
                        page.close()
                    _wait_clients(console, 0)
                browser.close()
        if "socket" in kinds:
            ctx = multiprocessing.get_context("spawn")
            ws_url = url.replace("http://", "ws://") + "/console"
            for n in counts:
                ready, stop, out = ctx.Queue(), ctx.Event(), ctx.Queue()
                proc = ctx.Process(target=_socket_clients, args=(ws_url, n, ready, stop, out))
                proc.start()
                for _ in range(n):
                    ready.get(timeout=60)
                _wait_clients(console, n)
                t0 = time.monotonic()
                result = _measure(url, console, args.workpiece)
                seconds = time.monotonic() - t0
                stop.set()
                result["kB_s"] = out.get(timeout=30) / n / seconds / 1e3
                proc.join(10)
                rows.append(("websocket (no rendering)", n, result))
                _wait_clients(console, 0)
        rows.append(("none (baseline again)", 0, _measure(url, console, args.workpiece)))
        server.should_exit = True
        thread.join(10)
    base = np.mean([r["fps"] for name, _, r in rows if name.startswith("none")])
    print(f"closed-loop sessions on '{args.workpiece}' paced at 30 fps; the console refreshes "
          f"at up to 12 Hz while a client is connected; worker frames/s from the session's "
          f"status; baseline = mean of the two runs without clients ({base:.1f})")
    print(f"{'clients':<26} {'n':>2} {'worker fps':>10} {'× base':>7} {'dropped':>7} "
          f"{'vision ms':>9} {'refresh/s':>9} {'refresh ms p50/p95':>19} "
          f"{'kB/s per client':>15}")
    for name, n, r in rows:
        kb = f"{r['kB_s']:.0f}" if "kB_s" in r else ""
        refresh = f"{r['refresh_ms']:.1f} / {r['refresh_p95']:.1f}" if n else ""
        print(f"{name:<26} {n:>2} {r['fps']:>10.1f} {r['fps'] / base:>7.2f} "
              f"{r['dropped']:>7} {r['vision_ms']:>9.2f} {r['refresh_hz'] if n else 0:>9.1f} "
              f"{refresh:>19} {kb:>15}")
    print("vision ms: the worker's processing per frame (moving average at the end); the "
          "simulated sensor renders in its own process and needs most of a core")
    print()
    found = latencies(args.repeat, "saddle")
    _print_latencies(found, args.repeat)
    doc.update(base_fps=float(base), rows=[{"clients": name, "n": n, **r} for name, n, r in rows],
               latencies_s=found)
    publish("console", doc, table(doc))


BEGIN, END = "<!-- console:begin -->", "<!-- console:end -->"


def table(doc: dict) -> str:
    """The docs' tables, from the results (generated, never typed)."""
    base = doc["base_fps"]
    lines = [f"`bench/console.py` on {doc['cores']} cores: closed-loop sessions on "
             f"`{doc['workpiece']}` paced at 30 fps; worker frames/s from the session's "
             f"status against the same session with no client (the baseline, before and "
             f"after, mean {base:.1f}); Chromium pages render with software WebGL on the "
             "same two cores (`bench/results/console.json`).", "",
             "| clients | n | worker fps | × baseline | dropped | vision ms | refresh/s | "
             "refresh ms p50 / p95 | kB/s per client |", "|---|---|---|---|---|---|---|---|---|"]
    for r in doc["rows"]:
        kb = f"{r['kB_s']:.0f}" if "kB_s" in r else ""
        refresh = (f"{r['refresh_hz']:.1f} | {r['refresh_ms']:.1f} / {r['refresh_p95']:.1f}"
                   if r["n"] else " | ")
        lines.append(f"| {r['clients']} | {r['n']} | {r['fps']:.1f} | {r['fps'] / base:.2f} "
                     f"| {r['dropped']} | {r['vision_ms']:.2f} | {refresh} | {kb} |")
    lines += ["", f"The operator's latencies in Chromium at 1440×900 on the simulated saddle "
              f"at 600 mm/min (s, from the mouse pressed at the button to the state in the "
              f"engine; median, min … max of {doc['repeat']}):", "",
              "| | median | min … max |", "|---|---|---|"]
    for what, values in doc["latencies_s"].items():
        v = np.array(values)
        lines.append(f"| {what} | {np.median(v):.2f} | {v.min():.2f} … {v.max():.2f} |")
    return "\n".join(lines)


def _print_latencies(found: dict[str, list[float]], repeat: int) -> None:
    print(f"operator latencies in Chromium at 1440×900 on the simulated saddle at 600 mm/min "
          f"(software WebGL on this machine; median, min, max of {repeat}; s, from the "
          "mouse pressed at the button to the state in the engine, polled every 5 ms)")
    for what, values in found.items():
        v = np.array(values)
        print(f"  {what:<32} {np.median(v):6.2f}   ({v.min():.2f} … {v.max():.2f})")


if __name__ == "__main__":
    main()
