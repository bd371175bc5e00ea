"""The console's view of the server (what ``frontend.actions.ConsoleActions`` asks, met
structurally: the backend never imports the console): the same teaching service,
request models and database as the REST API, so a path saved in the browser is in
``GET /api/paths``, a start is validated as ``POST /api/teach/start`` validates it, and a
session started over REST shows live in the browser."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, TypeVar

from pydantic import BaseModel, ValidationError
from sqlalchemy.orm import sessionmaker

from backend import errors
from backend.db import repository
from backend.db.engine import in_session
from backend.errors import Busy, Unavailable
from backend.reports import ReportFile
from backend.runtime import cameras, datafolder
from backend.runtime.idle import IdleSensor
from backend.runtime.offload import Busy as Full
from backend.runtime.offload import HeavyLimits, TooHeavy, Workers, shared_workers
from backend.schemas import (
    BaslerSourceSpec,
    CameraList,
    CellSetupModel,
    CellSetupVersion,
    CheckRequest,
    ExportRequest,
    PathSummary,
    PlcServerStatus,
    StageStatusModel,
    StartTeaching,
    first_error,
)
from backend.schemas.captures import CaptureRequest, ViewRequest
from backend.schemas.inspection import (
    InspectionReport,
    InspectionRequest,
    JointSpecModel,
    JointSpecVersion,
    ReportRequest,
    SpcReport,
)
from backend.services import calibrations, captures, inspection, library
from backend.services.captures import Captures
from backend.services.stage import NOT_CONFIGURED, StageLink
from backend.services.teaching.service import TeachingService
from backend.settings import Settings
from core.export import FORMATS, ExportResult
from core.formats.calibfile import Calibration
from core.formats.pathfile import ProcessedPath
from core.sim.workpieces import WORKPIECES
from core.teach.compare import Comparison
from core.teach.preview import PreviewState
from core.teach.session import SessionState
from core.teach.truth import TruePart

_MODELS: dict[str, type[BaseModel]] = {"start": StartTeaching, "export": ExportRequest,
                                       "cell": CellSetupModel, "camera": BaslerSourceSpec}


@dataclass(frozen=True, kw_only=True)
class ConsoleSettings:
    """What of the service's :class:`Settings` the console's actions use, and no more:
    the idle preview's frame rate (fps), the twin's seed and workpiece, whether the idle
    twin is rendered, the database URL, the calibration file, the data and recordings
    folders and the installation's robot URDF."""

    fps: float
    seed: int
    workpiece: str
    preview: bool
    database: str
    calibration_file: Path
    data_dir: Path
    recordings_dir: Path
    robot_urdf: Path | None

    @classmethod
    def of(cls, settings: Settings) -> ConsoleSettings:
        return cls(fps=settings.fps, seed=settings.seed, workpiece=settings.workpiece,
                   preview=settings.preview, database=settings.database,
                   calibration_file=settings.calibration_file, data_dir=settings.data_dir,
                   recordings_dir=settings.recordings_dir, robot_urdf=settings.robot_urdf)


def start_request(config: ConsoleSettings, request: Mapping[str, Any]) -> StartTeaching:
    """``request`` (as ``POST /api/teach/start`` takes it) with the server's frame rate and
    seed where it gives none, validated (:class:`backend.errors.Invalid` names the field)."""
    body = {"fps": config.fps, **request}
    source = body.get("source")
    if isinstance(source, Mapping) and source.get("kind", "simulated") == "simulated":
        body["source"] = {"seed": config.seed, **source}
    try:
        return StartTeaching.model_validate(body)
    except ValidationError as exc:
        raise errors.Invalid(first_error(exc)) from None


def default_start(config: ConsoleSettings) -> StartTeaching | None:
    """The start the console offers first: the simulated part under the idle sensor."""
    try:
        return start_request(config, {"source": {"kind": "simulated",
                                                 "workpiece": config.workpiece}})
    except errors.Invalid:
        return None


class ConsoleBridge:
    def __init__(self, config: ConsoleSettings, service: TeachingService, sessions: sessionmaker,
                 live: IdleSensor | None, captures: Captures | None = None, *,
                 heavy: HeavyLimits | None = None, workers: Workers | None = None,
                 plc_status: Callable[[], PlcServerStatus] | None = None) -> None:
        self.config, self.service, self.sessions, self.live = config, service, sessions, live
        #: seamteach's OPC UA server for the PLC, as it is now (None: not served)
        self._plc_status = plc_status
        self.captures = captures or Captures()
        #: the server's admission of heavy work (the console is one more client of it)
        self.heavy = heavy or HeavyLimits()
        self.workers = workers or shared_workers()

    def _heavy(self, job: Callable[..., R], *args: Any) -> R:
        """``job(db, *args)`` as the REST's heavy requests run it: admitted (the console
        is the client "console"), in a heavy-work process, past the limits stopped."""
        try:
            with self.heavy.admit("console"):
                result: R = self.workers.run(in_session, self.config.database, job, *args,
                                             cancel=lambda: False)
                return result
        except Full as exc:
            raise errors.Busy(str(exc)) from None
        except TooHeavy as exc:
            raise errors.Invalid(str(exc)) from None

    @contextmanager
    def _admitted(self) -> Iterator[None]:
        """Heavy work that stays in this process (its result holds the robot model the
        scene draws), admitted as the rest."""
        try:
            with self.heavy.admit("console"):
                yield
        except Full as exc:
            raise errors.Busy(str(exc)) from None

    # -- the engine ---------------------------------------------------------------
    def session(self) -> tuple[int, SessionState | None]:
        return self.service.generation, self.service.snapshot()

    def preparing(self) -> str:
        kernels = self.service.kernels
        return kernels.progress.text if kernels.preparing else ""

    def preview(self) -> PreviewState | None:
        """The idle sensor's newest frames; asking keeps it rendering (a browser
        watches)."""
        if self.live is None or not self.config.preview:
            return None
        self.live.watch()
        return self.live.latest.get()

    def workpiece(self) -> TruePart | None:
        if self.service.session is not None:  # the scene keeps the session's part
            return self.service.true_part
        if self.live is not None and self.config.preview and self.live.workpiece is not None:
            return self.live.workpiece.true_part
        return None

    def calibration(self) -> Calibration:
        session = self.service.session
        if session is not None and session.calibration is not None:  # (None: starting)
            return session.calibration
        return datafolder.calibration(self.config.calibration_file)

    def schema(self, model: Literal["start", "export", "cell", "camera"]) -> dict[str, Any]:
        return _MODELS[model].model_json_schema()

    def start(self, request: Mapping[str, Any]) -> None:
        """Validated by the REST model (errors name the field); the server's frame rate
        and seed unless the request gives them."""
        self.service.start(start_request(self.config, request))

    def prepare(self, request: Mapping[str, Any]) -> None:
        """The start the operator has set up (the fields changed): built ahead where it
        can be (the simulated twin). A request that would be refused prepares nothing
        (the start names its error)."""
        try:
            start = start_request(self.config, request)
        except errors.Invalid:
            return
        self.service.prepare(start)

    def stop(self) -> None:
        """Ask the engine to stop and return at once (the worker ends the run; the
        console's thread is never held while it does)."""
        self.service.stop(timeout=0.0)

    # -- cameras ------------------------------------------------------------------
    def cameras(self) -> CameraList:
        """The cameras pylon enumerates and the one selected (``GET /api/cameras``)."""
        return cameras.cameras(self.service.selected_camera)

    def select_camera(self, settings: Mapping[str, Any] | None) -> None:
        """The idle preview's camera and its settings, validated as ``PUT /api/camera``
        validates them (None: the simulated twin again)."""
        spec = None
        if settings is not None:
            try:
                spec = BaslerSourceSpec.model_validate({"kind": "basler", **settings})
            except ValidationError as exc:
                raise errors.Invalid(first_error(exc)) from None
        try:
            self.service.select_camera(spec, self.config.fps)
        except (Busy, Unavailable) as exc:
            raise errors.Invalid(f"camera: {exc}") from None

    # -- choices ------------------------------------------------------------------
    def workpieces(self) -> list[str]:
        return list(WORKPIECES)

    def recordings(self) -> list[str]:
        return [path for path, _ in datafolder.recordings(self.config.data_dir,
                                                          self.config.recordings_dir)]

    def formats(self) -> dict[str, str]:
        return {f.key: f.title for f in FORMATS.values()}

    # -- saved paths --------------------------------------------------------------
    def save(self, name: str, replace: bool = False) -> PathSummary:
        with self.sessions() as db:
            return PathSummary.of(library.save(db, self.service, name, replace=replace))

    def path_named(self, name: str) -> tuple[PathSummary | None, str]:
        with self.sessions() as db:
            found = repository.by_name(db, name.strip())
            return (None if found is None else PathSummary.of(found)), \
                library.free_name(db, name.strip())

    def paths(self) -> list[PathSummary]:
        with self.sessions() as db:
            rows, _ = repository.page(db, 0, 200)
            return [PathSummary.of(r) for r in rows]

    def path(self, path_id: int) -> ProcessedPath:
        with self.sessions() as db:
            return library.processed(db, path_id)

    def delete(self, path_id: int) -> None:
        with self.sessions() as db:
            repository.delete(db, library.row(db, path_id))

    def export(self, path_id: int, fmt: str, options: dict[str, Any]) -> ExportResult:
        return self._heavy(library.export_file, path_id, _request(fmt, options), True,
                           self.config.robot_urdf)

    def preview_export(self, path_id: int, fmt: str, options: dict[str, Any]
                       ) -> library.ProgramPreview:
        with self._admitted(), self.sessions() as db:
            return library.preview(db, path_id, _request(fmt, options),
                                   robot_urdf=self.config.robot_urdf)

    def check_export(self, path_id: int, fmt: str, options: dict[str, Any],
                     robot: str | None = None) -> library.CheckedProgram:
        """The program check (``GET /api/paths/{id}/export/check``)."""
        try:
            req = CheckRequest.model_validate({"format": fmt, "robot": robot, **options})
        except ValidationError as exc:
            raise errors.Invalid(first_error(exc)) from None
        with self._admitted(), self.sessions() as db:
            return library.check(db, path_id, req, self.config.robot_urdf)

    def cell(self) -> CellSetupVersion:
        with self.sessions() as db:
            return library.cell(db)

    def put_cell(self, setup: dict[str, Any]) -> CellSetupVersion:
        try:
            model = CellSetupModel.model_validate(setup)
        except ValidationError as exc:
            raise errors.Invalid(first_error(exc)) from None
        with self.sessions() as db:
            return library.put_cell(db, model)

    def stage(self) -> StageStatusModel:
        link = self.service.place.stage
        return link.status() if link is not None else StageStatusModel(
            configured=False, error=NOT_CONFIGURED)

    def plc_server(self) -> PlcServerStatus:
        return self._plc_status() if self._plc_status is not None else \
            PlcServerStatus(serving=False)

    def _link(self) -> StageLink:
        if self.service.place.stage is None:
            raise errors.Conflict(NOT_CONFIGURED)
        return self.service.place.stage

    def stage_connect(self) -> StageStatusModel:
        link = self._link()
        link.connect()
        return link.status()

    def stage_trust(self, certificate: str) -> StageStatusModel:
        link = self._link()
        link.trust(certificate)
        link.connect()
        return link.status()

    def compare(self, reference: int, other: int) -> Comparison:
        return self._heavy(library.compare, reference, other)


    # -- joint inspection ---------------------------------------------------------------
    def specs(self) -> list[JointSpecVersion]:
        with self.sessions() as db:
            return inspection.specs(db)

    def save_spec(self, spec: Mapping[str, Any], new: bool) -> JointSpecVersion:
        model = _valid(JointSpecModel, spec)
        with self.sessions() as db:
            return inspection.save_spec(db, model, new=new)

    def choose_spec(self, path_id: int, spec_id: int | None) -> None:
        with self.sessions() as db:
            inspection.choose_spec(db, library.row(db, path_id), spec_id)

    def inspect(self, path_id: int | None, request: Mapping[str, Any]) -> InspectionReport:
        req = _valid(InspectionRequest, request)
        if path_id is not None:
            return self._heavy(inspection.inspect, path_id, req)
        with self._admitted(), self.sessions() as db:
            try:
                # (the verdict reads the points, never the per-frame detections: a long
                # session's would take ten times its text in memory)
                document = self.service.current_document(detections=False)
            except errors.NotFound:
                raise errors.Conflict("no teaching session to inspect") from None
            spec, spec_id, version = inspection.resolve(db, None, req)
            return inspection.inspect_document(document, spec, req, name="current session",
                                               spec_id=spec_id, spec_version=version)

    def spc(self, path_id: int, request: Mapping[str, Any]) -> SpcReport:
        return self._heavy(inspection.spc, path_id, _valid(InspectionRequest, request))

    def report(self, path_id: int, request: Mapping[str, Any], fmt: str) -> ReportFile:
        return self._heavy(inspection.report_file, path_id,
                           _valid(ReportRequest, {**request, "format": fmt}))


    # -- calibration ----------------------------------------------------------------------
    def capture_open(self, board: str, square_mm: float, step: str = "intrinsics",
                     source: str = "simulated") -> dict[str, Any]:
        """A guided capture of one step (``POST /api/calibration/captures``)."""
        body = _valid(CaptureRequest, {"board": board, "square_mm": square_mm,
                                       "step": step, "source": source})
        return self.captures.open_request(body, self.service).status(self._calibration())

    def capture_view(self, capture_id: int, given: Mapping[str, Any] | None = None
                     ) -> tuple[dict[str, Any], Any, Any, Any]:
        """The next view from the capture's source, with ``given`` (``POST …/views``'s
        fields): (status, the board image H×W uint8, its corners N×2 px or None, the
        laser image or None)."""
        cap = self.captures.get(capture_id)
        cal = self._calibration()
        body = _valid(ViewRequest, given or {})
        status = captures.add_view(cap, cal, captures.view_input(body, cal),
                                   captures.camera_frames(self.service))
        view = cap.views[-1]
        return status, view.image, view.corners, view.laser

    def capture_poses(self, capture_id: int, document: Any) -> dict[str, Any]:
        """The robot's pose file (``PUT …/poses``)."""
        return captures.set_flange_poses(self.captures.get(capture_id), self._calibration(),
                                         document, "pose file")

    def capture_solve(self, capture_id: int, method: str = "park") -> dict[str, Any]:
        with self.sessions() as db:
            return captures.solve(db, self.service, self.config.calibration_file,
                                  self.captures.get(capture_id), self._calibration(),
                                  method=method)

    def calibration_versions(self, limit: int = 50) -> list[dict[str, Any]]:
        """The stored versions, newest first (``GET /api/calibration/versions``)."""
        with self.sessions() as db:
            current = calibrations.active(db, self.config.calibration_file)
            return [calibrations.summary(r, current).model_dump(mode="json")
                    for r in repository.calibration_history(db, limit)]

    def calibration_version(self, version: int) -> dict[str, Any]:
        """One version with its change against the one in use (``GET …/versions/{v}``)."""
        with self.sessions() as db:
            row = calibrations.get(db, version)
            change = calibrations.change_to_active(db, self.config.calibration_file, row)
            current = calibrations.active(db, self.config.calibration_file)
            return calibrations.summary(row, current, {"change": change}).model_dump(
                mode="json", exclude={"document"})

    def activate_calibration(self, version: int) -> None:
        with self.sessions() as db:
            calibrations.activate(db, self.service, self.config.calibration_file, version)

    def _calibration(self) -> Calibration:
        return datafolder.calibration(self.config.calibration_file)


T = TypeVar("T", bound=BaseModel)
R = TypeVar("R")


def _valid(model: type[T], data: Mapping[str, Any]) -> T:
    """``data`` as ``model`` validates it for REST (errors name the field)."""
    try:
        return model.model_validate(dict(data))
    except ValidationError as exc:
        raise errors.Invalid(first_error(exc)) from None


def _request(fmt: str, options: dict[str, Any]) -> ExportRequest:
    """The one export request model, as REST validates it (errors name the field)."""
    try:
        return ExportRequest.model_validate({"format": fmt, **options})
    except ValidationError as exc:
        raise errors.Invalid(first_error(exc)) from None
