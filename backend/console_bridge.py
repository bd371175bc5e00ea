"""The console's view of the server (:class:`frontend.actions.ConsoleActions`): the same
teaching service and database as the REST API, so a path saved in the browser is in
``GET /api/paths`` and a session started over REST shows live in the browser."""

from __future__ import annotations

from typing import Any

from pydantic import ValidationError
from sqlalchemy.orm import sessionmaker

from backend import operations, repository
from backend.schemas import (
    CellSetupModel,
    CellSetupVersion,
    ExportPreview,
    ExportRequest,
    first_error,
)
from backend.service import StartRequest, TeachingService
from backend.settings import Settings
from core.calibfile import Calibration
from core.compare import Comparison
from core.export import FORMATS
from core.path import ProcessedPath
from core.session import SessionState
from core.sim.live import LiveSimulation, LiveState
from core.sim.workpieces import WORKPIECES, Workpiece
from frontend.actions import Download, SavedPath, StartOptions


class ConsoleBridge:
    def __init__(self, settings: Settings, service: TeachingService, sessions: sessionmaker,
                 live: LiveSimulation | None) -> None:
        self.settings, self.service, self.sessions, self.live = settings, service, sessions, live

    # -- the engine ---------------------------------------------------------------
    def session(self) -> tuple[int, SessionState | None]:
        return self.service.generation, self.service.snapshot()

    def preview(self) -> LiveState | None:
        """The idle sensor's newest frames; asking keeps it rendering (a browser
        watches)."""
        if self.live is None or not self.settings.preview:
            return None
        self.live.watch()
        return self.live.latest.get()

    def workpiece(self) -> Workpiece | None:
        if self.service.session is not None:  # the scene keeps the session's part
            return self.service.workpiece
        if self.live is not None and self.settings.preview:
            return self.live.workpiece
        return None

    def calibration(self) -> Calibration:
        session = self.service.session
        if session is not None and session.calibration is not None:  # (None: starting)
            return session.calibration
        return operations.calibration(self.settings.calibration_file)

    def start(self, options: StartOptions) -> None:
        if not 100.0 <= options.speed_mm_min <= 20000.0:
            raise operations.Invalid("speed: 100–20000 mm/min")
        self.service.start(StartRequest(kind=options.kind, workpiece=options.workpiece,
                                        recording=options.recording,
                                        cti_file=options.cti_file, device=options.device,
                                        speed_mm_min=options.speed_mm_min,
                                        fps=self.settings.fps, seed=self.settings.seed))

    def stop(self) -> None:
        """Ask the engine to stop and return at once (the worker ends the run; the
        console's thread is never held while it does)."""
        self.service.stop(timeout=0.0)

    # -- choices ------------------------------------------------------------------
    def workpieces(self) -> list[str]:
        return list(WORKPIECES)

    def recordings(self) -> list[str]:
        return [path for path, _ in operations.recordings(self.settings.data_dir,
                                                          self.settings.recordings_dir)]

    def formats(self) -> dict[str, str]:
        return {f.key: f.title for f in FORMATS.values()}

    # -- saved paths --------------------------------------------------------------
    def save(self, name: str, replace: bool = False) -> SavedPath:
        with self.sessions() as db:
            return _saved(operations.save(db, self.service, name, replace=replace))

    def path_named(self, name: str) -> tuple[SavedPath | None, str]:
        with self.sessions() as db:
            found = repository.by_name(db, name.strip())
            return (None if found is None else _saved(found)), \
                operations.free_name(db, name.strip())

    def paths(self) -> list[SavedPath]:
        with self.sessions() as db:
            rows, _ = repository.page(db, 0, 200)
            return [_saved(r) for r in rows]

    def path(self, path_id: int) -> ProcessedPath:
        with self.sessions() as db:
            return operations.processed(db, path_id)

    def delete(self, path_id: int) -> None:
        with self.sessions() as db:
            repository.delete(db, operations.row(db, path_id))

    def export(self, path_id: int, fmt: str, options: dict[str, Any]) -> Download:
        with self.sessions() as db:
            result = operations.export(db, path_id, _request(fmt, options))
        return Download(result.filename, result.content, tuple(result.notes))

    def preview_export(self, path_id: int, fmt: str, options: dict[str, Any]
                       ) -> ExportPreview:
        with self.sessions() as db:
            return operations.preview(db, path_id, _request(fmt, options))

    def cell(self) -> CellSetupVersion:
        with self.sessions() as db:
            return operations.cell(db)

    def put_cell(self, setup: dict[str, Any]) -> CellSetupVersion:
        try:
            model = CellSetupModel.model_validate(setup)
        except ValidationError as exc:
            raise operations.Invalid(first_error(exc)) from None
        with self.sessions() as db:
            return operations.put_cell(db, model)

    def compare(self, reference: int, other: int) -> Comparison:
        with self.sessions() as db:
            return operations.compare(db, reference, other)


def _request(fmt: str, options: dict[str, Any]) -> ExportRequest:
    """The one export request model, as REST validates it (errors name the field)."""
    try:
        return ExportRequest.model_validate({"format": fmt, **options})
    except ValidationError as exc:
        raise operations.Invalid(first_error(exc)) from None


def _saved(row: Any) -> SavedPath:
    return SavedPath(id=row.id, name=row.name, points=row.points,
                     length_mm=float(row.length_mm))
