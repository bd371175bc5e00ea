"""The FastAPI application: lifespan owns the simulated sensor and the console."""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Annotated, Any

import cv2
from fastapi import Depends, FastAPI, HTTPException, Request, Response

from backend.settings import Settings
from core.sim.live import LiveSimulation
from core.sim.workpieces import make_workpiece


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or Settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        live = LiveSimulation(make_workpiece(settings.workpiece, seed=settings.seed),
                              fps=settings.fps, seed=settings.seed)
        live.start()
        console = None
        if settings.viser_enabled:
            from frontend.console import Console

            console = Console(live, host=settings.host, port=settings.viser_port)
        app.state.live = live
        try:
            yield
        finally:
            if console is not None:
                console.stop()
            live.stop()

    app = FastAPI(title="seamteach", lifespan=lifespan)
    app.state.settings = settings
    _routes(app)
    return app


def get_live(request: Request) -> LiveSimulation:
    return request.app.state.live


Live = Annotated[LiveSimulation, Depends(get_live)]


def _routes(app: FastAPI) -> None:
    from importlib.metadata import version

    @app.get("/api/health")
    def health(live: Live) -> dict[str, Any]:
        state = live.latest.get()
        return {"status": "ok" if live.running and state.error is None else "degraded",
                "sensor": "simulated", "error": state.error}

    @app.get("/api/version")
    def get_version() -> dict[str, str]:
        return {"version": version("seamteach")}

    @app.get("/api/live")
    def live_status(live: Live) -> dict[str, Any]:
        state = live.latest.get()
        newest = max((f for f in (state.led, state.laser) if f is not None),
                     key=lambda f: f.index, default=None)
        return {"workpiece": live.workpiece.name, "frames": state.frames,
                "passes": state.passes, "error": state.error,
                "frame": None if newest is None else {
                    "index": newest.index, "t": newest.t, "light": newest.light,
                    "stage": newest.stage.tolist()}}

    @app.get("/api/live/{light}.png", response_class=Response,
             responses={200: {"content": {"image/png": {}}}})
    def live_image(light: str, live: Live) -> Response:
        if light not in ("led", "laser"):
            raise HTTPException(404, f"unknown light {light!r}; use 'led' or 'laser'")
        state = live.latest.get()
        frame = state.led if light == "led" else state.laser
        if frame is None:
            raise HTTPException(503, "no frame captured yet")
        ok, png = cv2.imencode(".png", frame.image, [cv2.IMWRITE_PNG_COMPRESSION, 1])
        if not ok:
            raise HTTPException(500, "PNG encoding failed")
        return Response(png.tobytes(), media_type="image/png",
                        headers={"X-Frame-Index": str(frame.index)})
