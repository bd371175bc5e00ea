"""What the REST API and the console both do with saved paths: one implementation, two
front doors (routes map the exceptions to HTTP codes, the console to notifications)."""

from __future__ import annotations

import io
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from backend.db import repository
from backend.db.engine import TaughtPathRow
from backend.errors import Conflict, Invalid, NameTaken, NotFound
from backend.schemas import CellSetupModel, CellSetupVersion, ExportRequest
from backend.teaching.service import TeachingService
from core.errors import FormatError
from core.export import ExportError, ExportResult, export_path
from core.formats.pathfile import ProcessedPath, path_from_document
from core.teach.compare import Comparison, compare_paths


def free_name(db: Session, name: str) -> str:
    """``name`` if no path has it, else the first of 'name 2', 'name 3', … that is free."""
    if repository.by_name(db, name) is None:
        return name
    base = name[:190]
    k = 2
    while repository.by_name(db, f"{base} {k}") is not None:
        k += 1
    return f"{base} {k}"


def _name_taken(db: Session, name: str) -> NameTaken | None:
    found = repository.by_name(db, name)
    return None if found is None else NameTaken(name, found.id, free_name(db, name))


def rename(db: Session, path: TaughtPathRow, name: str) -> None:
    """Give ``path`` a new name (refused when another path has it)."""
    name = name.strip()
    if name == path.name:
        return
    taken = _name_taken(db, name)
    if taken is not None:
        raise taken
    path.name = name
    try:
        db.commit()
    except IntegrityError:  # taken meanwhile by a concurrent save
        db.rollback()
        raise _name_taken(db, name) or Conflict(f"name: '{name}' is already used") from None


def row(db: Session, path_id: int) -> TaughtPathRow:
    found = repository.get(db, path_id)
    if found is None:
        raise NotFound(f"no path with id {path_id}")
    return found


def save(db: Session, service: TeachingService, name: str, notes: str = "",
         document: dict[str, Any] | None = None, replace: bool = False) -> TaughtPathRow:
    """Save ``document``, or the current session's path when None, under a name no other
    path has; with ``replace`` a path of that name takes the new document (same id)."""
    name = name.strip()
    if not 1 <= len(name) <= 200:
        raise Invalid("name: 1 to 200 characters")
    existing = repository.by_name(db, name)
    if existing is not None and not replace:
        raise NameTaken(name, existing.id, free_name(db, name))
    if document is None:
        try:
            document = service.current_document()
        except NotFound:
            raise Conflict("no teaching session to save: post a document") from None
        if not document.get("points"):
            raise Conflict("the current session has no points yet")
    try:
        return repository.save(db, name, notes, document, replace=existing)
    except FormatError as exc:
        raise Invalid(str(exc)) from None
    except IntegrityError:  # the same name saved meanwhile by another client
        raise _name_taken(db, name) or Conflict(f"name: '{name}' is already used") from None


def cell(db: Session) -> CellSetupVersion:
    """The cell setup in use: the newest stored version, else the default (version 0)."""
    found = repository.latest_cell(db)
    if found is None:
        return CellSetupVersion(version=0, created=None, setup=CellSetupModel())
    return CellSetupVersion(version=found.id, created=found.created,
                            setup=CellSetupModel.model_validate(found.setup))


def put_cell(db: Session, setup: CellSetupModel) -> CellSetupVersion:
    """Store ``setup`` as the next version (validated by the core as well)."""
    try:
        setup.to_core()
    except ExportError as exc:
        raise Invalid(str(exc)) from None
    saved = repository.save_cell(db, setup.model_dump(mode="json"))
    return CellSetupVersion(version=saved.id, created=saved.created, setup=setup)


def _run_export(db: Session, path_id: int, req: ExportRequest,
                cancel: Callable[[], bool] | None = None
                ) -> tuple[TaughtPathRow, ExportResult, CellSetupVersion]:
    """The export of a saved path with the stored cell setup (and that setup)."""
    found = row(db, path_id)
    current = cell(db)
    try:
        result = export_path(found.document, req.format, req.options(
            found.name, current.setup.to_core(), current.version or None), cancel=cancel)
    except (ExportError, FormatError) as exc:
        raise Invalid(str(exc)) from None
    return found, result, current


def export(db: Session, path_id: int, req: ExportRequest, record: bool = True,
           cancel: Callable[[], bool] | None = None) -> ExportResult:
    """The saved path as a program in ``req.format`` with the stored cell setup; the
    export is recorded (with the options and the cell setup's version) when ``record``."""
    found, result, current = _run_export(db, path_id, req, cancel)
    if not record:
        return result
    try:
        repository.record_export(db, found, req.format, result.filename, {
            **req.model_dump(exclude={"format"}), "cell_version": current.version,
            "notes": list(result.notes)})
    except IntegrityError:  # the path was deleted meanwhile
        db.rollback()
        raise NotFound(f"no path with id {path_id}") from None
    return result


@dataclass(frozen=True)
class ProgramPreview:
    """What an export would write: ``head`` (the program's first lines), the summary, and
    its targets in the workpiece frame: ``p_work`` M×3 (mm), ``q_wxyz`` M×4, ``exact`` M
    (exact stop); M = 0 for formats without motion. One object in the server's process:
    REST turns it into JSON (``ExportPreview.of``), the console draws the arrays."""

    filename: str
    notes: tuple[str, ...]
    summary: dict[str, float]
    head: tuple[str, ...]
    p_work: NDArray[np.float64]
    q_wxyz: NDArray[np.float64]
    exact: NDArray[np.bool_]


def preview(db: Session, path_id: int, req: ExportRequest, lines: int = 40,
            cancel: Callable[[], bool] | None = None) -> ProgramPreview:
    """What an export would write, not recorded: the summary, the program's first
    ``lines`` and the targets' torch frames (workpiece frame) for the scene."""
    _, result, current = _run_export(db, path_id, req, cancel)
    plan = result.plan
    if result.filename.endswith(".zip"):
        with zipfile.ZipFile(io.BytesIO(result.content)) as z:
            text = "\n".join(f"--- {n}\n" + z.read(n).decode() for n in sorted(z.namelist(),
                                                                            key=_src_first))
    else:
        text = result.content.decode(errors="replace")
    summary: dict[str, float] = {}
    p, q, exact = np.zeros((0, 3)), np.zeros((0, 4)), np.zeros(0, bool)
    if plan is not None:
        summary = plan.summary(req.speed_mm_s, current.setup.reorient_speed_deg_s)
        p, R = plan.in_workpiece()  # (G-code is planned in the machine frame)
        q, exact = R.as_quat(scalar_first=True), np.asarray(plan.stop, bool)
    return ProgramPreview(filename=result.filename, notes=tuple(result.notes),
                          summary=summary, head=tuple(text.splitlines()[:lines]), p_work=p,
                          q_wxyz=q, exact=exact)


def _src_first(name: str) -> tuple[int, str]:
    return (0 if name.endswith((".src", ".ls", ".JBI")) else 1, name)



def processed(db: Session, path_id: int) -> ProcessedPath:
    return path_from_document(row(db, path_id).document).processed()


def compare_size(db: Session, reference: int, other: int) -> int:
    """The points of the two paths together (404 for a missing one)."""
    return row(db, reference).points + row(db, other).points


def compare_apart(database_url: str, reference: int, other: int) -> Comparison:
    """:func:`compare` in a process of its own (backend.offload): its own connection."""
    from sqlalchemy import create_engine
    from sqlalchemy.orm import Session as DbSession

    engine = create_engine(database_url)
    try:
        with DbSession(engine) as db:
            return compare(db, reference, other)
    finally:
        engine.dispose()


def compare(db: Session, reference: int, other: int) -> Comparison:
    ref, oth = processed(db, reference), processed(db, other)
    if len(ref.p) < 2 or len(oth.p) < 1:
        raise Invalid("reference: needs at least 2 points; other: at least 1")
    return compare_paths(ref.p, oth.p)
