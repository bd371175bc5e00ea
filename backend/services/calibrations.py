"""The calibration's history: every calibration stored as a version (who, when, the
document with its residuals and uncertainty), the one in use the file in the data folder
(``calibration.json``, which sessions read) and the most recently activated version;
activating any version — a new one, or a rollback — writes that file, refused while a
session runs. A calibration file found in the data folder that no version holds is
taken in as a version of its own."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

from sqlalchemy.orm import Session

from backend.db import repository
from backend.db.engine import CalibrationRow
from backend.errors import Busy, Invalid, NotFound
from backend.runtime import datafolder
from backend.schemas import CalibrationVersion
from backend.services.teaching.service import TeachingService
from calibration.compare import calibration_change
from core.errors import FormatError
from core.formats.atomic import atomic_copy
from core.formats.calibfile import (
    Calibration,
    calibration_fingerprint,
    calibration_from_dict,
    load_calibration,
    save_calibration,
)

#: the figures of a version shown in the history (from the calibration's own keys)
QUALITY_KEYS = ("reprojection_rms_px", "intrinsics_views", "intrinsics_view_names",
                "intrinsics_std", "residual_px", "laser_plane_rms_mm",
                "laser_plane_uncertainty", "laser_plane_views", "hand_eye",
                "hand_eye_displacement_rms_mm", "hand_eye_views")


def _valid(document: Any) -> Calibration:
    try:
        cal = calibration_from_dict(document, "calibration")
        calibration_from_dict(json.loads(json.dumps(cal.to_dict())), "calibration")
    except FormatError as exc:
        raise Invalid(str(exc)) from None
    return cal


def take_in_file(db: Session, path: Path) -> CalibrationRow | None:
    """The data folder's calibration file as a stored version (taken in when no version
    holds it; activated when none is), None without a valid file."""
    if not path.is_file():
        return None
    try:
        cal = load_calibration(path)
    except FormatError:
        return None
    doc = cal.to_dict()
    found = repository.calibration_by_fingerprint(db, calibration_fingerprint(doc))
    if found is not None:
        return found
    return repository.save_calibration(db, doc, calibration_fingerprint(doc),
                                       author="", note=f"found in the data folder ({path.name})",
                                       activate=repository.active_calibration(db) is None)


def store(db: Session, service: TeachingService, path: Path, document: Any, *,
          author: str = "", note: str = "", activate: bool = True) -> CalibrationRow:
    """Store ``document`` as a new version (validated: 422 naming the field), and
    activate it unless told not to (409 while a session runs, nothing stored then)."""
    cal = _valid(document)
    if activate and service.running():
        raise Busy("a teaching session is running: a calibration is activated while idle")
    take_in_file(db, path)  # the calibration in use so far stays in the history
    doc = cal.to_dict()
    row = repository.save_calibration(db, doc, calibration_fingerprint(doc), author, note,
                                      activate=False)
    if activate:
        _write(path, cal)
        repository.mark_active(db, row)
    return row


def activate(db: Session, service: TeachingService, path: Path, version: int
             ) -> CalibrationRow:
    """Make ``version`` the calibration in use (a rollback to an older one alike)."""
    row = get(db, version)
    if service.running():
        raise Busy("a teaching session is running: a calibration is activated while idle")
    take_in_file(db, path)
    _write(path, _valid(row.document))
    repository.mark_active(db, row)
    return row


def _write(path: Path, cal: Calibration) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.is_file():  # a link there is replaced, never followed
        atomic_copy(path, path.with_name(path.stem + ".previous" + path.suffix))
    save_calibration(cal, path)


def get(db: Session, version: int) -> CalibrationRow:
    row = repository.get_calibration(db, version)
    if row is None:
        raise NotFound(f"no calibration version {version}")
    return row


def active(db: Session, path: Path) -> CalibrationRow | None:
    take_in_file(db, path)
    return repository.active_calibration(db)


def change_to_active(db: Session, path: Path, row: CalibrationRow) -> dict[str, Any] | None:
    """How ``row`` differs from the calibration in use: the active version, else (no
    file in the data folder yet) the simulator's own, ``against_version`` None."""
    current = active(db, path)
    if current is not None:
        base, against = _valid(current.document), current.id
    else:
        base, against = datafolder.calibration(path), None
    change = calibration_change(base, _valid(row.document))
    return {"against_version": against, **asdict(change)}


def quality(document: dict[str, Any]) -> dict[str, Any]:
    return {k: document[k] for k in QUALITY_KEYS if k in document}


def version_of(db: Session, calibration: Any) -> int | None:
    """The stored version a path's calibration document is (by fingerprint)."""
    if not isinstance(calibration, dict):
        return None
    found = repository.calibration_by_fingerprint(db, calibration_fingerprint(calibration))
    return None if found is None else found.id


def summary(row: CalibrationRow, active: CalibrationRow | None,
            detail: dict[str, Any] | None = None) -> CalibrationVersion:
    """A version as the history lists it; with ``detail`` (``{"change": …}``) also its
    document and its change against the one in use."""
    return CalibrationVersion(
        version=row.id, created=row.created, author=row.author, note=row.note,
        active=active is not None and active.id == row.id, activated=row.activated,
        fingerprint=row.fingerprint, quality=quality(row.document),
        change=(detail or {}).get("change"),
        document=row.document if detail is not None else None)
