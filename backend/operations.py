"""What the REST API and the console both do with saved paths: one implementation, two
front doors (routes map the exceptions to HTTP codes, the console to notifications)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sqlalchemy.orm import Session

from backend import repository
from backend.db import TaughtPathRow
from backend.service import NotFound, TeachingService, resolve_inside
from core.calibfile import Calibration, load_calibration
from core.compare import Comparison, compare_paths
from core.errors import FormatError
from core.export import FORMATS, ExportError, ExportOptions, ExportResult, export_path
from core.path import ProcessedPath, path_from_document
from core.recording import Recording


class Conflict(RuntimeError):
    """The request cannot be done in the current state (no session, no points yet)."""


class Invalid(ValueError):
    """The request's content is wrong (the message names the field)."""


@dataclass(frozen=True)
class ExportRequest:
    format: str = "json"
    name: str | None = None
    speed_mm_s: float = 10.0
    work_deg: float = 0.0
    travel_deg: float = 10.0
    approach_mm: float = 20.0
    chord_tolerance_mm: float = 0.05


def row(db: Session, path_id: int) -> TaughtPathRow:
    found = repository.get(db, path_id)
    if found is None:
        raise NotFound(f"no path with id {path_id}")
    return found


def save(db: Session, service: TeachingService, name: str, notes: str = "",
         document: dict[str, Any] | None = None) -> TaughtPathRow:
    """Save ``document``, or the current session's path when None."""
    name = name.strip()
    if not 1 <= len(name) <= 200:
        raise Invalid("name: 1 to 200 characters")
    if document is None:
        try:
            document = service.current_document()
        except NotFound:
            raise Conflict("no teaching session to save: post a document") from None
        if not document.get("points"):
            raise Conflict("the current session has no points yet")
    try:
        return repository.save(db, name, notes, document)
    except FormatError as exc:
        raise Invalid(str(exc)) from None


def export(db: Session, path_id: int, req: ExportRequest) -> ExportResult:
    """The saved path as a program in ``req.format``; the export is recorded."""
    found = row(db, path_id)
    if req.format not in FORMATS:
        raise Invalid(f"format: unknown export format {req.format!r}; one of "
                      f"{', '.join(FORMATS)}")
    try:
        result = export_path(found.document, req.format, ExportOptions(
            name=req.name or found.name, speed_mm_s=req.speed_mm_s, work_deg=req.work_deg,
            travel_deg=req.travel_deg, approach_mm=req.approach_mm,
            chord_tolerance_mm=req.chord_tolerance_mm))
    except (ExportError, FormatError) as exc:
        raise Invalid(str(exc)) from None
    repository.record_export(db, found, req.format, result.filename, {
        "name": req.name, "speed_mm_s": req.speed_mm_s, "work_deg": req.work_deg,
        "travel_deg": req.travel_deg, "approach_mm": req.approach_mm,
        "chord_tolerance_mm": req.chord_tolerance_mm, "notes": list(result.notes)})
    return result


def processed(db: Session, path_id: int) -> ProcessedPath:
    return path_from_document(row(db, path_id).document)


def compare(db: Session, reference: int, other: int) -> Comparison:
    ref, oth = processed(db, reference), processed(db, other)
    if len(ref.p) < 2 or len(oth.p) < 1:
        raise Invalid("reference: needs at least 2 points; other: at least 1")
    return compare_paths(ref.p, oth.p)


def recordings(data_dir: Path, recordings_dir: Path) -> list[tuple[str, Recording]]:
    """The readable recording folders under ``recordings_dir``: (path relative to the data
    folder, the opened recording), sorted by path; unreadable folders are left out."""
    out = []
    if recordings_dir.is_dir():
        for folder in sorted(p for p in recordings_dir.iterdir()
                             if (p / "recording.json").is_file()):
            try:
                relative = str(folder.relative_to(data_dir))
                rec = Recording.open(resolve_inside(data_dir, relative), check_images=False)
            except (FormatError, ValueError):
                continue
            out.append((relative, rec))
    return out


def calibration(calibration_file: Path) -> Calibration:
    """The calibration in use: the file in the data folder, else the simulator's
    (:class:`Conflict` when the stored file does not load)."""
    if calibration_file.is_file():
        try:
            return load_calibration(calibration_file)
        except FormatError as exc:
            raise Conflict(f"the stored calibration is invalid: {exc}") from None
    from core.sim.rig import default_rig

    return default_rig().calibration()
