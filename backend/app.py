"""The FastAPI application: the lifespan owns the database, the teaching engine, the idle
live view and the viser console; routes are thin (see api_*.py)."""

from __future__ import annotations

import errno
import json
import threading
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any, Protocol

import cv2
from fastapi import FastAPI, HTTPException, Request, Response
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi_offline import FastAPIOffline
from sqlalchemy.exc import OperationalError

from backend import (
    api_camera,
    api_cell,
    api_paths,
    api_teach,
    console_proxy,
    memory,
    operations,
)
from backend.cameras import enable_emulation
from backend.console_bridge import ConsoleBridge
from backend.db import open_database, session_factory
from backend.deps import Auth, ServiceDep, SettingsDep
from backend.idle import IdleSensor
from backend.middleware import BodyLimit, CrossSiteGuard, HostGuard, SecurityHeaders, trusted_hosts
from backend.offload import HeavyLimits
from backend.schemas import CalibrationDocument, RecordingInfo
from backend.service import TeachingService
from backend.settings import Settings
from core.errors import FormatError
from core.formats.atomic import atomic_copy
from core.formats.calibfile import calibration_from_dict, save_calibration
from core.sim.live import LiveSimulation
from core.sim.workpieces import make_workpiece
from core.version import package_version


class ConsoleHandle(Protocol):
    """A running console (the viser scene and GUI) on a loopback ``port``, whose browser
    client lies in ``client_root``; it lets in only websockets that carry
    ``relay_headers(browser address)`` (the relay at /console/ sends them)."""

    @property
    def port(self) -> int: ...

    @property
    def client_root(self) -> Path: ...

    def relay_headers(self, address: str) -> dict[str, str]: ...

    def stop(self) -> None: ...


class ConsoleFactory(Protocol):
    """Starts a console on ``host:port`` over the server's engine and database (``actions``:
    a :class:`backend.console_bridge.ConsoleBridge`)."""

    def __call__(self, actions: ConsoleBridge, *, host: str, port: int,
                 token: str | None) -> ConsoleHandle: ...


#: the entry-point group a console registers in (``frontend.console`` as ``viser``): the
#: backend never imports the console, the console plugs into it
CONSOLE_GROUP = "seamteach.consoles"


def installed_console(name: str = "viser") -> ConsoleFactory:
    """The console installed under ``name`` in :data:`CONSOLE_GROUP`."""
    found = entry_points(group=CONSOLE_GROUP, name=name)
    if not found:
        raise RuntimeError(f"no console {name!r} installed (entry point group "
                           f"{CONSOLE_GROUP!r}); reinstall seamteach (pip install -e .)")
    factory: ConsoleFactory = next(iter(found)).load()
    return factory


def create_app(settings: Settings | None = None, *,
               console_factory: ConsoleFactory | None = None) -> FastAPI:
    """The app; its console is ``console_factory`` or the installed one (when
    ``settings.viser_enabled``)."""
    settings = settings or Settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        memory.limit_arenas()  # before the worker threads: see backend/memory.py
        trimmer = memory.Trimmer().start()
        settings.data_dir.mkdir(parents=True, exist_ok=True)
        engine = open_database(settings.database)
        app.state.sessions = session_factory(engine)
        enable_emulation(settings.camera_emulation)
        live = IdleSensor(LiveSimulation(make_workpiece(settings.workpiece, seed=settings.seed),
                                         fps=settings.fps, seed=settings.seed),
                          enabled=settings.preview)
        live.start()
        app.state.live = live
        service = TeachingService(settings.data_dir, live, settings.calibration_file,
                                  camera_emulation=settings.camera_emulation,
                                  gentl_producer=settings.gentl_producer)
        app.state.service = service
        if settings.warm_sensor:
            service.warm_up()
        console = None
        if settings.viser_enabled:
            # viser on the loopback only: browsers reach it through /console/ (the relay
            # checks their Origin), and with a token each one logs in
            console = (console_factory or installed_console())(
                ConsoleBridge(settings, service, app.state.sessions, live),
                host="127.0.0.1", port=settings.viser_port, token=settings.api_token)
            app.state.console = console
        try:
            yield
        finally:
            if console is not None:
                console.stop()
            service.shutdown()
            live.stop()
            engine.dispose()
            trimmer.stop()

    # the API's pages (/docs, /redoc) from the installed package: shop-floor networks
    # have no internet, and a CDN is code from elsewhere in the console's origin
    app = FastAPIOffline(title="seamteach", version=package_version(), lifespan=lifespan,
                  description="Vision-aided 3D path teaching for narrow butt joints: "
                              "teaching control, taught paths, robot program export, "
                              "calibration.")
    app.state.settings = settings
    app.state.heavy = HeavyLimits()
    #: set when the server is asked to stop (SIGTERM): open event streams end at once
    app.state.stopping = threading.Event()

    trusted = trusted_hosts(settings)
    app.add_middleware(BodyLimit, limit=settings.max_upload_bytes)
    app.add_middleware(CrossSiteGuard, trusted=trusted, allowed=settings.allowed_origins)
    app.add_middleware(SecurityHeaders)
    app.add_middleware(HostGuard, trusted=trusted)  # outermost: before anything else
    app.include_router(api_teach.router)
    app.include_router(api_paths.router)
    app.include_router(api_paths.formats_router)
    app.include_router(api_cell.router)
    app.include_router(api_camera.router)
    app.include_router(console_proxy.router)
    _system_routes(app)
    _error_handlers(app)
    return app


def _error_handlers(app: FastAPI) -> None:
    @app.exception_handler(RequestValidationError)
    async def invalid(_request: Request, exc: RequestValidationError) -> Response:
        """422 naming the field; the echoed input escaped to ASCII (a lone surrogate
        cannot be written as UTF-8: the default handler failed with a 500)."""
        body = json.dumps({"detail": jsonable_encoder(exc.errors())}, ensure_ascii=True)
        return Response(body, 422, media_type="application/json")

    @app.exception_handler(OSError)
    async def os_error(_request: Request, exc: OSError) -> JSONResponse:
        """Disk full: 507 with the reason (a 500 says nothing); other I/O errors name
        what failed, without server paths."""
        if exc.errno in (errno.ENOSPC, errno.EDQUOT):
            return JSONResponse({"detail": f"insufficient storage: {exc.strerror}"}, 507)
        return JSONResponse({"detail": f"storage error: {exc.strerror or exc}"}, 500)

    @app.exception_handler(OperationalError)
    async def db_error(_request: Request, exc: OperationalError) -> JSONResponse:
        if "full" in str(exc.orig).lower():
            return JSONResponse({"detail": "insufficient storage: the database is full"}, 507)
        return JSONResponse({"detail": "database error: the database cannot be used now"},
                            503)


def _system_routes(app: FastAPI) -> None:
    @app.get("/api/health", tags=["system"])
    async def health(request: Request, service: ServiceDep) -> dict[str, Any]:
        """The server is up; ``session_error`` reports a session that ended in error."""
        st = service.snapshot()
        live = request.app.state.live
        preview = live.latest.get()
        sensor = service.kind if st is not None and not st.finished else \
            live.kind if live.running else "none"
        return {"status": "ok", "sensor": sensor,
                "session_error": st.reason if st is not None and st.state == "error" else None,
                "error": preview.error}

    @app.get("/api/version", tags=["system"])
    async def get_version() -> dict[str, str]:
        return {"version": package_version()}

    @app.get("/api/live", tags=["live"])
    async def live_status(request: Request, service: ServiceDep) -> dict[str, Any]:
        """The newest frame: of the running session, else of the idle preview."""
        st = service.snapshot()
        live = request.app.state.live
        live.watch()
        state = live.latest.get()
        newest = max((f for f in (state.led, state.laser) if f is not None),
                     key=lambda f: f.index, default=None)
        return {"sensor": live.kind,
                "workpiece": None if live.workpiece is None else live.workpiece.name,
                "frames": state.frames,
                "passes": state.passes, "error": state.error,
                "session": None if st is None else {"state": st.state, "frames": st.frames},
                "frame": None if newest is None else {
                    "index": newest.index, "t": newest.t, "light": newest.light,
                    "stage": newest.stage.tolist()}}

    @app.get("/api/live/{light}.png", response_class=Response, tags=["live"],
             responses={200: {"content": {"image/png": {}}}})
    def live_image(light: str, request: Request, service: ServiceDep) -> Response:
        if light not in ("led", "laser"):
            raise HTTPException(404, f"unknown light {light!r}; use 'led' or 'laser'")
        st = service.snapshot()
        image, index = None, -1
        if st is not None and st.state in ("running", "finishing"):
            image = st.led_image if light == "led" else st.laser_image
        if image is None:
            request.app.state.live.watch()
            frame = getattr(request.app.state.live.latest.get(), light)
            if frame is not None:
                image, index = frame.image, frame.index
        if image is None:
            raise HTTPException(503, "no frame captured yet")
        ok, png = cv2.imencode(".png", image, [cv2.IMWRITE_PNG_COMPRESSION, 1])
        if not ok:
            raise HTTPException(500, "PNG encoding failed")
        return Response(png.tobytes(), media_type="image/png",
                        headers={"X-Frame-Index": str(index)})

    @app.get("/api/calibration", tags=["calibration"], response_model=CalibrationDocument)
    def get_calibration(settings: SettingsDep) -> dict[str, Any]:
        """The calibration in use (the file in the data folder, else the simulator's)."""
        try:
            return operations.calibration(settings.calibration_file).to_dict()
        except operations.Conflict as exc:
            raise HTTPException(409, str(exc)) from None

    @app.put("/api/calibration", tags=["calibration"], dependencies=[Auth],
             response_model=CalibrationDocument)
    def put_calibration(document: CalibrationDocument, settings: SettingsDep
                        ) -> dict[str, Any]:
        """Replace the calibration (validated against the format; the previous file is
        kept as calibration.previous.json). Validated and serialized before anything is
        written: a refused PUT changes nothing."""
        try:
            cal = calibration_from_dict(document, "calibration")
            calibration_from_dict(json.loads(json.dumps(cal.to_dict())), "calibration")
        except FormatError as exc:
            raise HTTPException(422, str(exc)) from None
        path = settings.calibration_file
        path.parent.mkdir(parents=True, exist_ok=True)
        if path.is_file():  # a link there is replaced, never followed
            previous = path.with_name(path.stem + ".previous" + path.suffix)
            atomic_copy(path, previous)
        save_calibration(cal, path)
        return cal.to_dict()

    @app.get("/api/recordings", response_model=list[RecordingInfo], tags=["recordings"])
    def recordings(settings: SettingsDep) -> list[RecordingInfo]:
        """Recording folders under ``recordings/`` in the data folder (replay one with
        ``POST /api/teach/start``, source kind "recording")."""
        return [RecordingInfo(path=path, frames=len(rec), fps=rec.fps,
                              image_size=list(rec.image_size))
                for path, rec in operations.recordings(settings.data_dir,
                                                       settings.recordings_dir)]

