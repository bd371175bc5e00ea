"""What REST, the console and the CLI do for joint inspection: the stored, versioned
specifications, the specification chosen per part, a path's inspection report and the
SPC charts of a seam's parts. Routes map the exceptions to HTTP codes (backend.errors)."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

import numpy as np
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from backend.db import repository
from backend.db.engine import TaughtPathRow
from backend.errors import Conflict, Invalid, NotFound
from backend.reports import ReportFile, render
from backend.schemas.inspection import (
    Chart,
    InspectionReport,
    InspectionRequest,
    JointSpecModel,
    JointSpecVersion,
    ReportRequest,
    SpcPart,
    SpcReport,
    Traceability,
)
from backend.services import library
from core.errors import FormatError
from core.formats.calibfile import calibration_fingerprint
from core.formats.pathfile import path_from_document
from core.inspect import JointSpec, SpecError, individuals_chart, inspect_path
from core.version import package_version

#: the most parts an SPC chart holds (the newest of the seam), and the most points they
#: may hold together (each part's document is judged: the request stays bounded)
MAX_SPC_PARTS = 200
MAX_SPC_POINTS = 1_000_000


def specs(db: Session) -> list[JointSpecVersion]:
    """The newest version of every stored specification."""
    return [JointSpecVersion.of(r) for r in repository.latest_specs(db)]


def spec(db: Session, spec_id: int) -> JointSpecVersion:
    row = repository.get_spec(db, spec_id)
    if row is None:
        raise NotFound(f"no specification with id {spec_id}")
    return JointSpecVersion.of(row)


def spec_history(db: Session, spec_id: int) -> list[JointSpecVersion]:
    """Every version of the specification that ``spec_id`` is a version of, newest first."""
    return [JointSpecVersion.of(r) for r in repository.spec_versions(db, spec(db, spec_id).name)]


def save_spec(db: Session, model: JointSpecModel, *, new: bool) -> JointSpecVersion:
    """Store ``model`` as version 1 of a new name (``new``; 409 when the name is used) or
    as the next version of its name (404 when there is none)."""
    existing = repository.spec_versions(db, model.name)
    if new and existing:
        raise Conflict(f"name: a specification '{model.name}' exists (id {existing[0].id}); "
                       "store a new version of it instead (PUT /api/specs/{id})")
    if not new and not existing:
        raise NotFound(f"no specification named '{model.name}'")
    try:
        row = repository.save_spec(db, model.name, model.model_dump(mode="json"))
    except IntegrityError:
        raise Conflict(f"name: '{model.name}' was saved meanwhile: try again") from None
    return JointSpecVersion.of(row)


def new_version(db: Session, spec_id: int, model: JointSpecModel) -> JointSpecVersion:
    """The next version of the specification ``spec_id`` is a version of (the body's
    name must be that specification's: renaming makes a new specification)."""
    current = spec(db, spec_id)
    if model.name != current.name:
        raise Invalid(f"name: '{model.name}' is not this specification's name "
                      f"('{current.name}'); post a new specification to rename")
    return save_spec(db, model, new=False)


def choose_spec(db: Session, path: TaughtPathRow, spec_id: int | None) -> None:
    """Judge ``path`` by the stored version ``spec_id`` (None: no choice)."""
    if spec_id is not None:
        spec(db, spec_id)
    path.spec_id = spec_id
    db.commit()


def resolve(db: Session, path: TaughtPathRow | None, req: InspectionRequest
            ) -> tuple[JointSpec, int | None, int | None]:
    """The specification a request judges by, with its stored id and version (None
    inline): the request's ``spec``, else its inline one, else the path's chosen one."""
    try:
        inline = req.inline_spec()
    except SpecError as exc:
        raise Invalid(str(exc)) from None
    if inline is not None:
        return inline, None, None
    spec_id = req.spec if req.spec is not None else (path.spec_id if path else None)
    if spec_id is None:
        raise Invalid("spec: none given and none chosen for this path (give spec=ID of a "
                      "stored specification, or preset / *_max_mm with thickness_mm)")
    found = spec(db, spec_id)
    return found.spec.to_core(), found.id, found.version


def inspect_document(document: dict[str, Any], spec: JointSpec, req: InspectionRequest, *,
                     reference: np.ndarray | None = None, path_id: int | None = None,
                     name: str = "", seam: str = "", notes: str = "",
                     taught: datetime | None = None, spec_id: int | None = None,
                     spec_version: int | None = None) -> InspectionReport:
    """The inspection report of a ``seamteach-path/1`` document (422 for a bad one)."""
    try:
        path = path_from_document(document, "path").processed()
    except FormatError as exc:
        raise Invalid(str(exc)) from None
    if len(path.p) == 0:
        raise Invalid("path: no points to inspect")
    if reference is not None and len(reference) < 2:
        raise Invalid("reference: needs at least 2 points")
    try:
        result = inspect_path(path, spec=spec, reference=reference, risk=req.risk,
                              min_confidence=req.min_confidence,
                              min_coverage_pct=req.min_coverage_pct)
    except SpecError as exc:
        raise Invalid(str(exc)) from None
    calib = document.get("calibration")
    trace = Traceability(
        path_id=path_id, path_name=name, seam=seam or name, taught=taught,
        source=str(document.get("source", ""))[:300], notes=notes, operator=req.operator,
        inspected=datetime.now(UTC), seamteach_version=package_version(),
        calibration_version=calibration_fingerprint(calib if isinstance(calib, dict)
                                                    else None),
        spec_id=spec_id, spec_version=spec_version)
    return InspectionReport.of(result, spec=spec, risk=req.risk,
                               min_confidence=req.min_confidence, traceability=trace)


def inspect(db: Session, path_id: int, req: InspectionRequest) -> InspectionReport:
    """The inspection report of the saved path ``path_id``."""
    row = library.row(db, path_id)
    spec_core, spec_id, version = resolve(db, row, req)
    reference = None
    if req.reference is not None:
        reference = path_from_document(library.row(db, req.reference).document).p
    return inspect_document(row.document, spec_core, req, reference=reference,
                            path_id=row.id, name=row.name, seam=row.seam, notes=row.notes,
                            taught=row.created, spec_id=spec_id, spec_version=version)


def _median(values: list[float | None]) -> float | None:
    x = np.array([v for v in values if v is not None], float)
    return round(float(np.median(x)), 5) if len(x) else None


def spc(db: Session, path_id: int, req: InspectionRequest) -> SpcReport:
    """The parts sharing ``path_id``'s seam (its newest :data:`MAX_SPC_PARTS` within
    :data:`MAX_SPC_POINTS` points, oldest first), each judged by the same specification,
    and the I-MR charts of each part's median gap and median step with Cpk against the
    limit."""
    row = library.row(db, path_id)
    spec_core, spec_id, version = resolve(db, row, req)
    parts, reports = [], []
    rows, left_out = repository.parts_of_seam(db, row.seam, MAX_SPC_PARTS, MAX_SPC_POINTS)
    for part in rows:
        rep = inspect_document(part.document, spec_core, req, path_id=part.id,
                               name=part.name, seam=part.seam, taught=part.created,
                               spec_id=spec_id, spec_version=version)
        reports.append(rep)
        parts.append(SpcPart(path_id=part.id, path_name=part.name, taught=part.created,
                             verdict=rep.verdict, gap_median_mm=_median(rep.points.gap_mm),
                             step_median_mm=_median(rep.points.step_mm)))
    charts = []
    for q, attr in (("gap", "gap_median_mm"), ("step", "step_median_mm")):
        values = [getattr(p, attr) for p in parts if getattr(p, attr) is not None]
        if values:
            charts.append(Chart.of(q, "median", individuals_chart(
                values, usl_mm=spec_core.limit_mm(q))))
    return SpcReport(seam=row.seam, spec=JointSpecModel.of(spec_core), parts=parts,
                     charts=charts, parts_left_out=left_out)


def report_file(db: Session, path_id: int, req: ReportRequest) -> ReportFile:
    """The inspection report of a saved path as a file; the HTML one adds the seam's SPC
    charts."""
    rep = inspect(db, path_id, req)
    return render(rep, req.format, spc(db, path_id, req) if req.format == "html" else None)
