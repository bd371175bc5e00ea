"""The REST API: one router per resource (routes are thin; the work is in the library,
the teaching service and core)."""

from __future__ import annotations

from fastapi import APIRouter

from backend.api import (
    calibration,
    camera,
    cell,
    inspection,
    live,
    paths,
    recordings,
    stage,
    system,
    teach,
)

#: every route of the API, in the order of the documentation
ROUTERS: tuple[APIRouter, ...] = (teach.router, paths.router, paths.formats_router,
                                  inspection.router, inspection.specs_router,
                                  cell.router, cell.robots_router, stage.router, stage.plc_router,
                                  camera.router,
                                  live.router, calibration.router, recordings.router,
                                  system.router)
