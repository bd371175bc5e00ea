"""The sensor's calibration: the one in use, and its history — every calibration a
version (who, when, residuals, uncertainty), the difference to the one in use shown
before activating, rollback to any version; activating is refused while a session runs."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Path, Query

from backend import calibrations, datafolder
from backend.api._http import http_errors
from backend.db import repository
from backend.db.engine import CalibrationRow
from backend.deps import Auth, DbDep, ServiceDep, SettingsDep
from backend.errors import Conflict
from backend.schemas import MAX_ID, CalibrationDocument, CalibrationVersion, StoredStr

router = APIRouter(prefix="/api/calibration", tags=["calibration"])
Version = Annotated[int, Path(ge=1, le=MAX_ID, description="a calibration version")]
Author = Annotated[StoredStr, Query(max_length=200, description="who calibrated")]
Note = Annotated[StoredStr, Query(max_length=2000)]


def _summary(row: CalibrationRow, active: CalibrationRow | None,
             detail: dict[str, Any] | None = None) -> CalibrationVersion:
    doc = row.document if detail is not None else None
    return CalibrationVersion(
        version=row.id, created=row.created, author=row.author, note=row.note,
        active=active is not None and active.id == row.id, activated=row.activated,
        fingerprint=row.fingerprint, quality=calibrations.quality(row.document),
        change=(detail or {}).get("change"), document=doc)


@router.get("", response_model=CalibrationDocument)
def get_calibration(settings: SettingsDep) -> dict[str, Any]:
    """The calibration in use (the file in the data folder, else the simulator's)."""
    try:
        return datafolder.calibration(settings.calibration_file).to_dict()
    except Conflict as exc:
        raise HTTPException(409, str(exc)) from None


@router.put("", dependencies=[Auth], response_model=CalibrationDocument,
            responses={409: {"description": "a teaching session is running"}})
def put_calibration(document: CalibrationDocument, settings: SettingsDep, db: DbDep,
                    service: ServiceDep, author: Author = "", note: Note = ""
                    ) -> dict[str, Any]:
    """Replace the calibration in use: stored as a new version and activated (validated
    first: a refused PUT changes nothing; the previous file is kept as
    calibration.previous.json and its version in the history). 409 while a session
    runs."""
    with http_errors():
        row = calibrations.store(db, service, settings.calibration_file, document,
                                 author=author, note=note, activate=True)
    return row.document


@router.post("/versions", dependencies=[Auth], response_model=CalibrationVersion,
             status_code=201)
def add_version(document: CalibrationDocument, settings: SettingsDep, db: DbDep,
                service: ServiceDep, author: Author = "", note: Note = ""
                ) -> CalibrationVersion:
    """Store a calibration as a new version without activating it: its difference to the
    one in use comes back (``change``), to check before ``/activate``."""
    with http_errors():
        row = calibrations.store(db, service, settings.calibration_file, document,
                                 author=author, note=note, activate=False)
        change = calibrations.change_to_active(db, settings.calibration_file, row)
        return _summary(row, calibrations.active(db, settings.calibration_file),
                        {"change": change})


@router.get("/versions", response_model=list[CalibrationVersion])
def list_versions(settings: SettingsDep, db: DbDep,
                  limit: Annotated[int, Query(ge=1, le=500)] = 50) -> list[CalibrationVersion]:
    """The stored versions, newest first (the one in use marked ``active``)."""
    active = calibrations.active(db, settings.calibration_file)
    return [_summary(r, active) for r in repository.calibration_history(db, limit)]


@router.get("/versions/{version}", response_model=CalibrationVersion)
def get_version(version: Version, settings: SettingsDep, db: DbDep) -> CalibrationVersion:
    """One version with its document and how it differs from the one in use."""
    with http_errors():
        row = calibrations.get(db, version)
        change = calibrations.change_to_active(db, settings.calibration_file, row)
        return _summary(row, calibrations.active(db, settings.calibration_file),
                        {"change": change})


@router.post("/versions/{version}/activate", dependencies=[Auth],
             response_model=CalibrationVersion,
             responses={409: {"description": "a teaching session is running"}})
def activate_version(version: Version, settings: SettingsDep, db: DbDep,
                     service: ServiceDep) -> CalibrationVersion:
    """Make this version the calibration in use (a rollback alike); 409 while a session
    runs."""
    with http_errors():
        row = calibrations.activate(db, service, settings.calibration_file, version)
        return _summary(row, row, {"change": None})
