"""The sensor's calibration: the one in use, and its history — every calibration a
version (who, when, residuals, uncertainty), the difference to the one in use shown
before activating, rollback to any version; activating is refused while a session runs."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, HTTPException, Path, Query, Request, Response

from backend.api._http import http_errors
from backend.db import repository
from backend.deps import Auth, CalibrationFileDep, DbDep, ServiceDep
from backend.errors import Conflict
from backend.runtime import datafolder
from backend.schemas import MAX_ID, CalibrationDocument, CalibrationVersion, StoredStr
from backend.schemas.captures import CaptureRequest, PosesRequest, ViewRequest
from backend.services import calibrations, captures
from backend.services.captures import Captures

router = APIRouter(prefix="/api/calibration", tags=["calibration"])
Version = Annotated[int, Path(ge=1, le=MAX_ID, description="a calibration version")]
Author = Annotated[StoredStr, Query(max_length=200, description="who calibrated")]
Note = Annotated[StoredStr, Query(max_length=2000)]


@router.get("", response_model=CalibrationDocument)
def get_calibration(calibration_file: CalibrationFileDep) -> dict[str, Any]:
    """The calibration in use (the file in the data folder, else the simulator's)."""
    try:
        return datafolder.calibration(calibration_file).to_dict()
    except Conflict as exc:
        raise HTTPException(409, str(exc)) from None


@router.put("", dependencies=[Auth], response_model=CalibrationDocument,
            responses={409: {"description": "a teaching session is running"}})
def put_calibration(document: CalibrationDocument, calibration_file: CalibrationFileDep, db: DbDep,
                    service: ServiceDep, author: Author = "", note: Note = ""
                    ) -> dict[str, Any]:
    """Replace the calibration in use: stored as a new version and activated (validated
    first: a refused PUT changes nothing; the previous file is kept as
    calibration.previous.json and its version in the history). 409 while a session
    runs."""
    with http_errors():
        row = calibrations.store(db, service, calibration_file, document,
                                 author=author, note=note, activate=True)
    return row.document


@router.post("/versions", dependencies=[Auth], response_model=CalibrationVersion,
             status_code=201)
def add_version(document: CalibrationDocument, calibration_file: CalibrationFileDep, db: DbDep,
                service: ServiceDep, author: Author = "", note: Note = ""
                ) -> CalibrationVersion:
    """Store a calibration as a new version without activating it: its difference to the
    one in use comes back (``change``), to check before ``/activate``."""
    with http_errors():
        row = calibrations.store(db, service, calibration_file, document,
                                 author=author, note=note, activate=False)
        change = calibrations.change_to_active(db, calibration_file, row)
        return calibrations.summary(row, calibrations.active(db, calibration_file),
                        {"change": change})


@router.get("/versions", response_model=list[CalibrationVersion])
def list_versions(calibration_file: CalibrationFileDep, db: DbDep,
                  limit: Annotated[int, Query(ge=1, le=500)] = 50) -> list[CalibrationVersion]:
    """The stored versions, newest first (the one in use marked ``active``)."""
    active = calibrations.active(db, calibration_file)
    return [calibrations.summary(r, active) for r in repository.calibration_history(db, limit)]


@router.get("/versions/{version}", response_model=CalibrationVersion)
def get_version(version: Version, calibration_file: CalibrationFileDep, db: DbDep
                ) -> CalibrationVersion:
    """One version with its document and how it differs from the one in use."""
    with http_errors():
        row = calibrations.get(db, version)
        change = calibrations.change_to_active(db, calibration_file, row)
        return calibrations.summary(row, calibrations.active(db, calibration_file),
                        {"change": change})


@router.post("/versions/{version}/activate", dependencies=[Auth],
             response_model=CalibrationVersion,
             responses={409: {"description": "a teaching session is running"}})
def activate_version(version: Version, calibration_file: CalibrationFileDep, db: DbDep,
                     service: ServiceDep) -> CalibrationVersion:
    """Make this version the calibration in use (a rollback alike); 409 while a session
    runs."""
    with http_errors():
        row = calibrations.activate(db, service, calibration_file, version)
        return calibrations.summary(row, row, {"change": None})



CaptureId = Annotated[int, Path(ge=1, le=MAX_ID)]


def _captures(request: Request) -> Captures:
    return request.app.state.captures


@router.post("/captures", dependencies=[Auth], status_code=201,
             responses={409: {"description": "source camera: no camera selected"}})
def open_capture(body: CaptureRequest, request: Request, calibration_file: CalibrationFileDep,
                 service: ServiceDep) -> dict[str, Any]:
    """Open a guided capture of one calibration step."""
    with http_errors():
        cap = _captures(request).open_request(body, service)
        return cap.status(datafolder.calibration(calibration_file))


@router.get("/captures/{capture_id}")
def capture_status(capture_id: CaptureId, request: Request, calibration_file: CalibrationFileDep
                   ) -> dict[str, Any]:
    """The views so far (found or why not), the image's coverage (the empty regions
    named), the board's tilts and what the step still needs."""
    with http_errors():
        return _captures(request).get(capture_id).status(
            datafolder.calibration(calibration_file))


@router.post("/captures/{capture_id}/views", dependencies=[Auth])
def capture_view(capture_id: CaptureId, body: ViewRequest, request: Request,
                 calibration_file: CalibrationFileDep, service: ServiceDep) -> dict[str, Any]:
    """Add a view (uploaded, the twin's next one, or the camera's newest frames); the
    status after it."""
    with http_errors():
        cap = _captures(request).get(capture_id)
        cal = datafolder.calibration(calibration_file)
        return captures.add_view(cap, cal, captures.view_input(body, cal),
                                 captures.camera_frames(service))


@router.put("/captures/{capture_id}/poses", dependencies=[Auth])
def capture_poses(capture_id: CaptureId, body: PosesRequest, request: Request,
                  calibration_file: CalibrationFileDep) -> dict[str, Any]:
    """The robot step's flange poses from the robot's pose file, one per view."""
    with http_errors():
        return captures.set_flange_poses(_captures(request).get(capture_id),
                                         datafolder.calibration(calibration_file),
                                         body.poses)


@router.post("/captures/{capture_id}/solve", dependencies=[Auth])
def capture_solve(capture_id: CaptureId, request: Request, calibration_file: CalibrationFileDep,
                  db: DbDep, service: ServiceDep, author: Author = "",
                  method: Annotated[Literal["tsai", "park", "horaud", "andreff",
                                            "daniilidis"], Query(
                      description="robot step: cv2.calibrateHandEye's method")] = "park"
                  ) -> dict[str, Any]:
    """Solve the step, stored as a new version — not activated: its change against the
    one in use comes back; ``/versions/{v}/activate`` uses it. Every step answers the
    residuals per view, the rejected views and why, warnings; intrinsics: their 1σ and
    the projection's 1σ over the image (the map, at the centre, where the seam is imaged,
    the worst, what the measurement needs); laser: each plane with its uncertainty;
    stage / robot: the hand-eye."""
    with http_errors():
        cap = _captures(request).get(capture_id)
        return captures.solve(db, service, calibration_file, cap,
                              datafolder.calibration(calibration_file), author,
                              method)


@router.delete("/captures/{capture_id}", dependencies=[Auth], status_code=204)
def close_capture(capture_id: CaptureId, request: Request) -> Response:
    with http_errors():
        _captures(request).close(capture_id)
    return Response(status_code=204)
