"""The FastAPI application: the lifespan owns the database, the teaching engine, the idle
live view and the viser console; routes are thin, one module per resource in ``backend/api/``."""

from __future__ import annotations

import errno
import threading
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any, Protocol

from fastapi import FastAPI, Request, Response
from fastapi.encoders import jsonable_encoder
from fastapi.exception_handlers import http_exception_handler
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi_offline import FastAPIOffline
from sqlalchemy.exc import OperationalError
from starlette.exceptions import HTTPException as StarletteHTTPException

from backend import api
from backend.console import relay
from backend.console.bridge import ConsoleBridge, ConsoleSettings, default_start
from backend.db.engine import open_database, session_factory
from backend.middleware import BodyLimit, CrossSiteGuard, HostGuard, SecurityHeaders, trusted_hosts
from backend.plc.job import JobRunner
from backend.plc.server import PlcServer, PlcServerOptions
from backend.runtime import memory
from backend.runtime.cameras import enable_emulation
from backend.runtime.datafolder import relative_message
from backend.runtime.idle import IdleSensor
from backend.runtime.offload import HeavyLimits, shared_workers
from backend.services import calibrations, library
from backend.services.captures import Captures
from backend.services.stage import StageAccess, StageLink
from backend.services.teaching.service import TeachingService
from backend.settings import Settings
from core.children import end_children
from core.formats.jsonvalues import strict_dumps
from core.formats.nodemap import NodeMap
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
    a :class:`backend.console.bridge.ConsoleBridge`)."""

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


def stage_access(settings: Settings) -> StageAccess | None:
    """The PLC's endpoint and login from the settings (None: no OPC UA stage)."""
    if settings.stage_endpoint is None:
        return None
    password = settings.stage_password
    return StageAccess(endpoint=settings.stage_endpoint, security=settings.stage_security,
                       user=settings.stage_user,
                       password=None if password is None else password.get_secret_value(),
                       pki_dir=settings.pki_dir)


def plc_server(settings: Settings, service: TeachingService, sessions: Any) -> PlcServer:
    """seamteach's OPC UA server for the PLC, from the settings."""
    config = PlcServerOptions(host=settings.plc_server_host,
                             port=settings.plc_server_port or 4841,
                             security=settings.plc_server_security,
                             users={k: v.get_secret_value()
                                    for k, v in settings.plc_users.items()},
                             anonymous_read=settings.plc_anonymous_read,
                             pki_dir=settings.pki_dir)
    return PlcServer(config, JobRunner(service, sessions,
                                       program_format=settings.plc_program_format))


def _node_map(app: FastAPI) -> NodeMap | None:
    """The node map of the cell setup in use."""
    with app.state.sessions() as db:
        return library.cell(db).setup.node_map()


def create_app(settings: Settings | None = None, *,
               console_factory: ConsoleFactory | None = None) -> FastAPI:
    """The app; its console is ``console_factory`` or the installed one (when
    ``settings.viser_enabled``)."""
    settings = settings or Settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        memory.limit_arenas()  # before the worker threads: see backend/runtime/memory.py
        trimmer = memory.Trimmer().start()
        settings.data_dir.mkdir(parents=True, exist_ok=True)
        engine = open_database(settings.database)
        app.state.sessions = session_factory(engine)
        with app.state.sessions() as db:  # the calibration in use is a version from the start
            calibrations.take_in_file(db, settings.calibration_file)
        enable_emulation(settings.camera_emulation)
        live = IdleSensor(LiveSimulation(make_workpiece(settings.workpiece, seed=settings.seed),
                                         fps=settings.fps, seed=settings.seed),
                          enabled=settings.preview)
        live.start()
        app.state.live = live
        stage = StageLink(stage_access(settings), node_map=lambda: _node_map(app))
        app.state.stage = stage
        service = TeachingService(settings.data_dir, live, settings.calibration_file,
                                  camera_emulation=settings.camera_emulation,
                                  gentl_producer=settings.gentl_producer, stage=stage)
        app.state.service = service
        if settings.warm_sensor:  # the console's first twin, as its fields start
            service.warm_up(default_start(ConsoleSettings.of(settings)))
            app.state.workers.warm()  # a heavy-work process, imported while nobody waits
        plc = None
        if settings.plc_server_port is not None:  # the PLC's door: its jobs and results
            plc = plc_server(settings, service, app.state.sessions)
            plc.start()
        app.state.plc = plc
        console = None
        if settings.viser_enabled:
            # viser on the loopback only: browsers reach it through /console/ (the relay
            # checks their Origin), and with a token each one logs in
            console = (console_factory or installed_console())(
                ConsoleBridge(ConsoleSettings.of(settings), service, app.state.sessions, live,
                              captures=app.state.captures, heavy=app.state.heavy,
                              workers=app.state.workers,
                              plc_status=None if plc is None else plc.status),
                host="127.0.0.1", port=settings.viser_port, token=settings.api_token)
            app.state.console = console
        try:
            yield
        finally:
            if console is not None:
                console.stop()
            if plc is not None:
                plc.stop()
            service.shutdown()
            stage.shutdown()
            live.stop()
            end_children("seamteach-sim")  # (a session that did not stop in time)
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
    app.state.workers = shared_workers()  # (the process's: every app here uses them)
    app.state.captures = Captures()
    #: set when the server is asked to stop (SIGTERM): open event streams end at once
    app.state.stopping = threading.Event()

    trusted = trusted_hosts(settings)
    app.add_middleware(BodyLimit, limit=settings.max_upload_bytes)
    app.add_middleware(CrossSiteGuard, trusted=trusted, allowed=settings.allowed_origins)
    app.add_middleware(SecurityHeaders)
    app.add_middleware(HostGuard, trusted=trusted)  # outermost: before anything else
    for router in (*api.ROUTERS, relay.router):
        app.include_router(router)
    _error_handlers(app)
    return app


def _error_handlers(app: FastAPI) -> None:
    @app.exception_handler(RequestValidationError)
    async def invalid(_request: Request, exc: RequestValidationError) -> Response:
        """422 naming the field; the echoed input escaped to ASCII (a lone surrogate
        cannot be written as UTF-8: the default handler failed with a 500) and strict JSON
        (an echoed NaN or infinity as a string, never a bare literal)."""
        body = strict_dumps({"detail": jsonable_encoder(exc.errors())}, ensure_ascii=True)
        return Response(body, 422, media_type="application/json")

    @app.exception_handler(StarletteHTTPException)
    async def refused(request: Request, exc: StarletteHTTPException) -> Response:
        """Every refusal's text without the server's paths: inside the data folder
        relative to it, a configured file outside it by its name (docs/security.md)."""
        if isinstance(exc.detail, str):
            st: Settings = app.state.settings
            exc.detail = relative_message(exc.detail, st.data_dir, files=(
                st.calibration_file, st.robot_urdf, st.camera_emulation, st.gentl_producer))
        return await http_exception_handler(request, exc)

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
