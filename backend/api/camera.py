"""Cameras: what pylon enumerates, and the camera the idle preview shows (its exposures and
gain, editable while no session runs)."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException

from backend.deps import Auth, FrameRateDep, ServiceDep
from backend.errors import Busy, Unavailable
from backend.runtime import cameras
from backend.schemas import BaslerSourceSpec, CameraList

router = APIRouter(prefix="/api", tags=["cameras"])


@router.get("/cameras", response_model=CameraList)
def list_cameras(service: ServiceDep) -> CameraList:
    """The Basler cameras pylon enumerates (serial, model), and the one selected."""
    return cameras.cameras(service.selected_camera)


@router.put("/camera", response_model=CameraList, dependencies=[Auth],
            responses={409: {"description": "a session is running, or no such camera"}})
def select_camera(body: BaslerSourceSpec, service: ServiceDep,
                  fps: FrameRateDep) -> CameraList:
    """Show this camera in the idle preview, with these exposures and gain (the console's
    camera settings; a session on it takes them as its source)."""
    try:
        service.select_camera(body, fps)
    except (Busy, Unavailable) as exc:
        raise HTTPException(409, f"camera: {exc}") from None
    return cameras.cameras(service.selected_camera)


@router.delete("/camera", response_model=CameraList, dependencies=[Auth])
def release_camera(service: ServiceDep, fps: FrameRateDep) -> CameraList:
    """Back to the simulated twin in the idle preview (the camera is released)."""
    try:
        service.select_camera(None, fps)
    except (Busy, Unavailable) as exc:
        raise HTTPException(409, f"camera: {exc}") from None
    return cameras.cameras(None)
