"""The sensor's calibration in use: read it, replace it."""

from __future__ import annotations

import json
from typing import Any

from fastapi import APIRouter, HTTPException

from backend import datafolder
from backend.deps import Auth, SettingsDep
from backend.errors import Conflict
from backend.schemas import CalibrationDocument
from core.errors import FormatError
from core.formats.atomic import atomic_copy
from core.formats.calibfile import calibration_from_dict, save_calibration

router = APIRouter(prefix="/api/calibration", tags=["calibration"])


@router.get("", response_model=CalibrationDocument)
def get_calibration(settings: SettingsDep) -> dict[str, Any]:
    """The calibration in use (the file in the data folder, else the simulator's)."""
    try:
        return datafolder.calibration(settings.calibration_file).to_dict()
    except Conflict as exc:
        raise HTTPException(409, str(exc)) from None


@router.put("", dependencies=[Auth], response_model=CalibrationDocument)
def put_calibration(document: CalibrationDocument, settings: SettingsDep) -> dict[str, Any]:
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
