"""What the REST API and the console both do with saved paths: one implementation, two
front doors (routes map the exceptions to HTTP codes, the console to notifications)."""

from __future__ import annotations

import io
import zipfile
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from backend.db import repository
from backend.db.engine import JsonText, TaughtPathRow
from backend.errors import Conflict, Invalid, NameTaken, NotFound, Unavailable
from backend.schemas import (
    CellSetupModel,
    CellSetupVersion,
    CheckRequest,
    ExportPreview,
    ExportRequest,
    ProgramCheckReport,
    RobotInfo,
)
from backend.services import calibrations
from backend.services.teaching.service import TeachingService
from core.errors import FormatError
from core.export import CellSetup, ExportError, ExportOptions, ExportResult, export_path
from core.export.cell import ROBOT_MODELS
from core.export.motion import ExportCancelled
from core.formats.calibfile import calibration_fingerprint
from core.formats.pathfile import Detection, ProcessedPath, document_text, path_from_document
from core.robots import ProgramCheck, RobotModel, RobotUnavailable, load_model
from core.robots.program import ROBOT_FORMATS, check_program, export_checked, runs_on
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
         document: dict[str, Any] | None = None, replace: bool = False,
         seam: str | None = None) -> TaughtPathRow:
    """Save ``document``, or the current session's path when None, under a name no other
    path has; with ``replace`` a path of that name takes the new document (same id).
    ``seam``: the seam it is a part of (default: its name)."""
    name = name.strip()
    if not 1 <= len(name) <= 200:
        raise Invalid("name: 1 to 200 characters")
    existing = repository.by_name(db, name)
    if existing is not None and not replace:
        raise NameTaken(name, existing.id, free_name(db, name))
    detections: Iterable[Detection] | None = None
    if document is None:
        try:  # (its detections streamed from the session's log into the stored text)
            document, detections = service.current_streamed()
        except NotFound:
            raise Conflict("no teaching session to save: post a document") from None
        if not document.get("points"):
            raise Conflict("the current session has no points yet")
    version = calibrations.version_of(db, document.get("calibration")) \
        if isinstance(document, dict) else None
    if version is not None and "calibration_version" not in document:
        document = {**document, "calibration_version": version}  # the document records it
    text = None if detections is None else JsonText("".join(document_text(document,
                                                                          detections)))
    try:
        saved = repository.save(db, name, notes, document, replace=existing,
                                seam=None if seam is None else seam.strip(), text=text)
        saved.calibration_version = version
        db.commit()
        return saved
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


def robot_model(key: str, robot_urdf: Path | None = None) -> RobotModel:
    """The robot model ``key`` (``robot_urdf``: the server's URDF for "urdf");
    :class:`Unavailable` (503) when it cannot be loaded here (an extra not installed), a
    422 naming ``robot`` for "urdf" on a server without one."""
    if key == "urdf" and robot_urdf is None:
        raise Invalid("robot: 'urdf' is the server's own robot, and this server has none "
                      "(SEAMTEACH_ROBOT_URDF)")
    try:
        return load_model(key, urdf_path=robot_urdf)
    except RobotUnavailable as exc:
        raise Unavailable(str(exc)) from None


def robots(robot_urdf: Path | None = None) -> list[RobotInfo]:
    """Every robot model, with its limits and speeds where it loads here, else why not."""
    out = []
    for key in ROBOT_MODELS:
        try:
            m = robot_model(key, robot_urdf)
        except (Unavailable, Invalid) as exc:
            out.append(RobotInfo(key=key, available=False, reason=str(exc)))
            continue
        out.append(RobotInfo(key=key, title=m.title, controller=m.controller or None,
                             available=True, analytic=m.arm.analytic,
                             joint_limits_deg=[[round(float(v), 4) for v in pair]
                                               for pair in m.limits_deg],
                             joint_speeds_deg_s=[round(float(v), 4) for v in m.speeds_deg_s],
                             meshes=m.mesh_urdf is not None))
    return out


def program(document: Any, fmt: str, options: ExportOptions, *,
            robot_urdf: Path | None = None, cancel: Callable[[], bool] | None = None
            ) -> tuple[ExportResult, ProgramCheck | None]:
    """The program of a path document, checked on the cell's robot first where its
    controller runs ``fmt`` and written with the checked arm configuration (the REST
    export, the console's and the CLI's)."""
    try:
        key = options.cell.robot.model
        if not key or fmt not in ROBOT_FORMATS:
            return export_path(document, fmt, options, cancel=cancel), None
        try:
            model = robot_model(key, robot_urdf)
        except (Unavailable, Invalid) as exc:  # the program still goes out: the controller
            result = export_path(document, fmt, options, cancel=cancel)
            return replace(result, notes=(*result.notes, f"not checked: {exc}")), None
        return export_checked(document, fmt, options, model)
    except ExportCancelled:
        raise
    except (ExportError, FormatError) as exc:
        raise Invalid(str(exc)) from None


def calibration_label(path: TaughtPathRow) -> str | None:
    """How a program header names the calibration the path was taught with: its stored
    version and fingerprint (None when the path carries none)."""
    doc = path.calibration if isinstance(path.calibration, dict) else None
    if doc is None:
        return None
    fingerprint = calibration_fingerprint(doc)
    return fingerprint if path.calibration_version is None else \
        f"version {path.calibration_version} ({fingerprint})"


def _run_export(db: Session, path_id: int, req: ExportRequest,
                cancel: Callable[[], bool] | None = None, robot_urdf: Path | None = None
                ) -> tuple[TaughtPathRow, ExportResult, CellSetupVersion, ProgramCheck | None]:
    """The export of a saved path with the stored cell setup (and that setup, and the
    program check when the cell names a robot)."""
    found = row(db, path_id)
    current = cell(db)
    try:
        options = replace(req.options(found.name, current.setup.to_core(),
                                      current.version or None),
                          calibration=calibration_label(found))
    except ExportError as exc:
        raise Invalid(str(exc)) from None
    result, check = program(found.document, req.format, options, robot_urdf=robot_urdf,
                            cancel=cancel)
    return found, result, current, check


@dataclass(frozen=True)
class CheckedProgram:
    """A program check (``check``: its samples, joints and verdicts), the targets it
    checked in the workpiece frame (``p_work`` M×3, mm), the model's ``urdf`` for the
    scene, and whether the export writes the checked configuration (``written``)."""

    check: ProgramCheck
    fmt: str
    p_work: NDArray[np.float64]
    written: bool
    model: RobotModel
    #: for the scene, in the workpiece frame: the base to the workpiece (4×4, mm)
    T_work_base: NDArray[np.float64]

    def report(self) -> ProgramCheckReport:
        return ProgramCheckReport.of(self.check, self.fmt, self.p_work, self.written)

    def arm_work_mm(self) -> NDArray[np.float64]:
        """The arm along the motion as polylines in the workpiece frame (N×K×3, mm: the
        base, the joints, the flange, the TCP; NaN where out of reach)."""
        q = np.radians(self.check.q_deg)
        n, k = len(q), len(self.model.arm.points(np.zeros(6)))
        out = np.full((n, k + 1, 3), np.nan)
        T = self.T_work_base
        for i in np.flatnonzero(np.all(np.isfinite(q), axis=1)):
            out[i, :k] = self.model.arm.points(q[i]) @ T[:3, :3].T + T[:3, 3]
            out[i, k] = self.check.samples.p[i]
        return out


def check(db: Session, path_id: int, req: CheckRequest, robot_urdf: Path | None = None
          ) -> CheckedProgram:
    """The program check of a saved path's ``req.format`` program on ``req.robot`` (default:
    the cell setup's robot), with a placement suggestion where one helps."""
    found = row(db, path_id)
    current = cell(db)
    return check_document(found.document, found.name, req, current.setup.to_core(),
                          current.version or None, robot_urdf)


def check_document(document: Any, name: str, req: CheckRequest, setup: CellSetup,
                   cell_version: int | None = None, robot_urdf: Path | None = None
                   ) -> CheckedProgram:
    """:func:`check` of a path document (the CLI's)."""
    key = req.robot or setup.robot.model
    if not key:
        raise Invalid("robot: name a robot model, or set one in the cell setup "
                      "(robot.model)")
    if req.format not in ROBOT_FORMATS:
        raise Invalid(f"format: {req.format} is not a robot program (one of "
                      f"{', '.join(ROBOT_FORMATS)})")
    model = robot_model(key, robot_urdf)
    try:
        options = req.options(name, setup, cell_version)
        result = check_program(document, req.format, options, model)
    except (ExportError, FormatError) as exc:
        raise Invalid(str(exc)) from None
    assert result.plan is not None
    written = setup.robot.model == key and runs_on(model, req.format) and \
        result.configurations is not None
    return CheckedProgram(result, req.format, result.plan.p, written, model,
                          np.asarray(np.linalg.inv(setup.T_base_workpiece), np.float64))


def export(db: Session, path_id: int, req: ExportRequest, record: bool = True,
           cancel: Callable[[], bool] | None = None, robot_urdf: Path | None = None
           ) -> ExportResult:
    """The saved path as a program in ``req.format`` with the stored cell setup; the
    export is recorded (with the options and the cell setup's version) when ``record``."""
    found, result, current, _ = _run_export(db, path_id, req, cancel, robot_urdf)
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
    format: str = ""
    #: the program check on the cell's robot (None: no robot, or not its format)
    check: ProgramCheck | None = None


def preview(db: Session, path_id: int, req: ExportRequest, lines: int = 40,
            cancel: Callable[[], bool] | None = None, robot_urdf: Path | None = None
            ) -> ProgramPreview:
    """What an export would write, not recorded: the summary, the program's first
    ``lines`` and the targets' torch frames (workpiece frame) for the scene."""
    _, result, current, checked = _run_export(db, path_id, req, cancel, robot_urdf)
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
                          q_wxyz=q, exact=exact, format=req.format, check=checked)


def _src_first(name: str) -> tuple[int, str]:
    return (0 if name.endswith((".src", ".ls", ".JBI")) else 1, name)



def processed(db: Session, path_id: int) -> ProcessedPath:
    return path_from_document(row(db, path_id).document).processed()


def compare(db: Session, reference: int, other: int) -> Comparison:
    ref, oth = processed(db, reference), processed(db, other)
    if len(ref.p) < 2 or len(oth.p) < 1:
        raise Invalid("reference: needs at least 2 points; other: at least 1")
    return compare_paths(ref.p, oth.p)


# the heavy requests' jobs (backend.runtime.offload runs them in a process of their own: what
# they return is what the route answers, small and picklable)

def check_report(db: Session, path_id: int, req: CheckRequest, robot_urdf: Path | None
                 ) -> ProgramCheckReport:
    """:func:`check`'s report (``GET /api/paths/{id}/export/check``)."""
    return check(db, path_id, req, robot_urdf).report()


def export_file(db: Session, path_id: int, req: ExportRequest, record: bool,
                robot_urdf: Path | None) -> ExportResult:
    """:func:`export`'s file and notes (not its motion plan)."""
    return replace(export(db, path_id, req, record=record, robot_urdf=robot_urdf), plan=None)


def preview_report(db: Session, path_id: int, req: ExportRequest, robot_urdf: Path | None
                   ) -> ExportPreview:
    """:func:`preview` as the REST answer."""
    return ExportPreview.of(preview(db, path_id, req, robot_urdf=robot_urdf))
