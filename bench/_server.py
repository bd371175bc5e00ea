"""The app under a real uvicorn server in this process (as `seamteach serve` runs it),
and one paced closed-loop session over REST: shared by the server benchmarks."""

from __future__ import annotations

import socket
import threading
import time

import httpx
import uvicorn

from backend.app import create_app
from backend.settings import Settings


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def serve(settings: Settings) -> tuple[uvicorn.Server, threading.Thread, str]:
    """Start the app; (server, its thread, base URL). Stop: ``server.should_exit =
    True`` and join the thread."""
    port = free_port()
    app = create_app(settings)
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port,
                                           log_level="warning"))
    server.app = app
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    while not server.started:
        time.sleep(0.02)
    url = f"http://127.0.0.1:{port}"
    with httpx.Client(base_url=url, timeout=30) as c:  # (no start before they are ready)
        while c.get("/api/status").json()["kernels"]["state"] == "preparing":
            time.sleep(0.1)
    return server, thread, url


def session(url: str, workpiece: str) -> dict:
    """A closed-loop session paced at 30 fps (as on the real rig); its final status."""
    with httpx.Client(base_url=url, timeout=120) as c:
        r = c.post("/api/teach/start", json={"source": {"kind": "simulated",
                                                        "workpiece": workpiece,
                                                        "realtime": True}})
        r.raise_for_status()
        started = r.json()["session"]
        while True:
            s = c.get("/api/status").json()
            if s["session"] == started and s["state"] in ("done", "error"):
                return s
            time.sleep(0.1)
