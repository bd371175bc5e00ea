"""FastAPI dependencies: the service objects held by the app, the settings' fields a route
uses (each one its own dependency: a route never sees the whole :class:`Settings`), and
authentication."""

from __future__ import annotations

import secrets
from pathlib import Path
from typing import Annotated

from fastapi import Depends, HTTPException, Request
from sqlalchemy.orm import Session, sessionmaker

from backend.schemas import PlcServerStatus
from backend.services.stage import StageLink
from backend.services.teaching.service import TeachingService
from backend.settings import Settings


async def get_settings(request: Request) -> Settings:
    return request.app.state.settings


async def get_service(request: Request) -> TeachingService:
    return request.app.state.service


async def get_stage(request: Request) -> StageLink:
    return request.app.state.stage


async def get_plc_status(request: Request) -> PlcServerStatus:
    plc = getattr(request.app.state, "plc", None)  # (a PlcServer, a layer above)
    return plc.status() if plc is not None else PlcServerStatus(serving=False)


async def get_db(request: Request):
    factory: sessionmaker = request.app.state.sessions
    with factory() as session:
        yield session


def authorized(request: Request, settings: Settings) -> bool:
    """Does the request carry the token (always true when none is configured)?"""
    token = settings.api_token
    if not token:
        return True
    # compare bytes: headers arrive as bytes (Starlette decodes them as latin-1), the token
    # may be any Unicode (UTF-8); a non-ASCII header is just a wrong token
    header = request.headers.get("authorization", "").encode("latin-1")
    scheme, _, given = header.partition(b" ")
    return scheme.lower() == b"bearer" and secrets.compare_digest(given.strip(),
                                                                  token.encode("utf-8"))


async def require_token(request: Request, settings: Annotated[Settings, Depends(get_settings)]
                  ) -> None:
    """Mutating requests need ``Authorization: Bearer <token>`` when a token is set."""
    if not authorized(request, settings):
        raise HTTPException(401, "missing or wrong bearer token (Authorization header)",
                            headers={"WWW-Authenticate": "Bearer"})


async def is_authorized(request: Request,
                        settings: Annotated[Settings, Depends(get_settings)]) -> bool:
    return authorized(request, settings)


async def get_calibration_file(settings: Annotated[Settings, Depends(get_settings)]) -> Path:
    return settings.calibration_file


async def get_robot_urdf(settings: Annotated[Settings, Depends(get_settings)]) -> Path | None:
    return settings.robot_urdf


async def get_frame_rate(settings: Annotated[Settings, Depends(get_settings)]) -> float:
    return settings.fps


async def get_data_dir(settings: Annotated[Settings, Depends(get_settings)]) -> Path:
    return settings.data_dir


async def get_recordings_dir(settings: Annotated[Settings, Depends(get_settings)]) -> Path:
    return settings.recordings_dir


#: does the request carry the token (reads that show more to an authorised client)
AuthorizedDep = Annotated[bool, Depends(is_authorized)]
#: the calibration file in use (``SEAMTEACH_CALIBRATION_PATH`` or the data folder's)
CalibrationFileDep = Annotated[Path, Depends(get_calibration_file)]
#: the installation's own robot URDF (``SEAMTEACH_ROBOT_URDF``), None: none
RobotUrdfDep = Annotated[Path | None, Depends(get_robot_urdf)]
#: the idle preview's frame rate (fps)
FrameRateDep = Annotated[float, Depends(get_frame_rate)]
DataDirDep = Annotated[Path, Depends(get_data_dir)]
RecordingsDirDep = Annotated[Path, Depends(get_recordings_dir)]
ServiceDep = Annotated[TeachingService, Depends(get_service)]
#: the link to the cell's PLC (the OPC UA stage)
StageDep = Annotated[StageLink, Depends(get_stage)]
#: seamteach's OPC UA server for the PLC, as it is now
PlcStatusDep = Annotated[PlcServerStatus, Depends(get_plc_status)]
DbDep = Annotated[Session, Depends(get_db)]
Auth = Depends(require_token)
