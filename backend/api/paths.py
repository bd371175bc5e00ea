"""Saved taught paths: CRUD, robot program export, comparison."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Path, Query, Request, Response
from fastapi.concurrency import run_in_threadpool
from fastapi.exceptions import RequestValidationError
from pydantic import ValidationError
from sqlalchemy.orm import sessionmaker

from backend.api._heavy import HEAVY_RESPONSES, heavy
from backend.api._http import http_errors as _http_errors
from backend.db import repository
from backend.deps import Auth, AuthorizedDep, DbDep, RobotUrdfDep, ServiceDep
from backend.runtime.heavy import loads, quiet_gc
from backend.schemas import (
    MAX_ID,
    CheckRequest,
    CompareRequest,
    Comparison,
    ExportPreview,
    ExportRequest,
    PatchPath,
    PathDetail,
    PathPage,
    PathSummary,
    ProgramCheckReport,
    SavePath,
)
from backend.services import library
from backend.services.teaching.service import TeachingService
from core.export import FORMATS

router = APIRouter(prefix="/api/paths", tags=["paths"])
PathId = Annotated[int, Path(ge=1, le=MAX_ID, description="id of a saved path")]


def _row(db, path_id: PathId):
    with _http_errors():
        return library.row(db, path_id)


@router.post("", response_model=PathSummary, status_code=201, dependencies=[Auth],
             openapi_extra={"requestBody": {"required": True, "content": {
                 "application/json": {"schema": SavePath.model_json_schema(
                     ref_template="#/components/schemas/{model}")}}}})
async def save_path(request: Request, service: ServiceDep) -> PathSummary:
    """Save the current session's path, or a posted seamteach-path/1 document (at most
    ``MAX_PATH_POINTS`` points). The body is parsed, validated and stored off the event
    loop: a large document never delays other requests."""
    raw = await request.body()
    return await run_in_threadpool(_save, request.app.state.sessions, service, raw)


def _save(sessions: sessionmaker, service: TeachingService, raw: bytes) -> PathSummary:
    with quiet_gc():
        try:  # lone surrogates survive (json fallback): the model then names the field
            parsed = loads(raw)
        except (ValueError, RecursionError) as exc:
            raise RequestValidationError([{"type": "json_invalid", "loc": ["body"],
                                           "msg": f"invalid JSON: {str(exc)[:200]}"}]
                                         ) from None
        try:
            body = SavePath.model_validate(parsed)
        except ValidationError as exc:
            raise RequestValidationError(exc.errors(include_url=False, include_input=False)
                                         ) from None
        with sessions() as db, _http_errors():
            return PathSummary.of(library.save(db, service, body.name, body.notes,
                                               body.document, replace=body.replace,
                                               seam=body.seam))


@router.get("", response_model=PathPage)
def list_paths(db: DbDep, offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
               limit: Annotated[int, Query(ge=1, le=200)] = 50) -> PathPage:
    """Saved paths, newest first."""
    rows, total = repository.page(db, offset, limit)
    return PathPage(items=[PathSummary.of(r) for r in rows], total=total, offset=offset,
                    limit=limit)


@router.get("/{path_id}", response_model=PathDetail)
def get_path(path_id: PathId, db: DbDep) -> PathDetail:
    with quiet_gc():
        row = _row(db, path_id)
        exports = [{"format": e.format, "filename": e.filename,
                    "created": e.created.isoformat(), "options": e.options}
                   for e in row.exports]
        return PathDetail(**PathSummary.of(row).model_dump(), document=row.document,
                          exports=exports)


@router.patch("/{path_id}", response_model=PathSummary, dependencies=[Auth])
def patch_path(path_id: PathId, body: PatchPath, db: DbDep) -> PathSummary:
    row = _row(db, path_id)
    with _http_errors():
        if body.name is not None:
            library.rename(db, row, body.name)
    if body.notes is not None:
        row.notes = body.notes
    if body.seam is not None:
        row.seam = body.seam.strip()
    db.commit()
    return PathSummary.of(row)


@router.delete("/{path_id}", status_code=204, dependencies=[Auth])
def delete_path(path_id: PathId, db: DbDep) -> Response:
    repository.delete(db, _row(db, path_id))
    return Response(status_code=204)


@router.get("/{path_id}/export", response_class=Response,
            responses={200: {"content": {"application/octet-stream": {}}}, **HEAVY_RESPONSES})
async def export(path_id: PathId, options: Annotated[ExportRequest, Query()],
                 request: Request, allowed: AuthorizedDep,
                 robot_urdf: RobotUrdfDep) -> Response:
    """The path as a robot program / file download (``format``: see ``GET
    /api/export-formats``), with the stored cell setup (``GET /api/cell``). Recorded in
    the path's export history (its newest 100) when the request carries the token (or
    none is configured); anonymous downloads are not recorded. A heavy request (with a
    robot in the cell setup it checks the program on it first): admitted as every heavy
    request, and stopped when the client goes away."""
    result = await heavy(request, library.export_file, path_id, options,
                         allowed, robot_urdf)
    return Response(result.content, media_type=result.media_type, headers={
        "Content-Disposition": f'attachment; filename="{result.filename}"'})


@router.get("/{path_id}/export/preview", response_model=ExportPreview,
            responses=HEAVY_RESPONSES)
async def export_preview(path_id: PathId, options: Annotated[ExportRequest, Query()],
                         request: Request, robot_urdf: RobotUrdfDep) -> ExportPreview:
    """What the export would write (not recorded): summary (targets, exact stops, blends,
    length, duration), the program's first lines, the torch frames of the targets, and
    the program check's verdict when the cell setup names a robot whose controller runs
    the format. A heavy request."""
    return await heavy(request, library.preview_report, path_id, options, robot_urdf)


@router.get("/{path_id}/export/check", response_model=ProgramCheckReport,
            responses={503: {"description": "the robot model cannot be loaded here, or "
                             "the check passed the server's limits for heavy work"},
                       **{k: v for k, v in HEAVY_RESPONSES.items() if k != 503}})
async def export_check(path_id: PathId, options: Annotated[CheckRequest, Query()],
                       request: Request, robot_urdf: RobotUrdfDep) -> ProgramCheckReport:
    """Can the robot run the program? The export's motion (its query options) sampled
    every ≤ 1 mm / 1° through the robot's joints (``robot``, default the cell setup's):
    per target its joint solution and flags (unreachable, joint_limit, singular,
    configuration_change, joint_speed), the flagged stretches along the seam, the worst
    margin of each kind, the cycle time, and a work-object rotation that removes what the
    placement causes, where one is found. A heavy request (a numeric model's suggestion
    searches dozens of placements)."""
    return await heavy(request, library.check_report, path_id, options, robot_urdf)


@router.post("/compare", response_model=Comparison, dependencies=[Auth],
             responses=HEAVY_RESPONSES)
async def compare(body: CompareRequest, request: Request) -> Comparison:
    """Deviation of one saved path from another, per point and summarized. A heavy
    request: in a low-priority process of its own (a live session keeps its frame rate),
    admitted as every heavy request, and stopped when the client goes away."""
    c = await heavy(request, library.compare, body.reference, body.other)
    return Comparison(deviation_mm=c.deviation_mm.round(5).tolist(), max_mm=c.max_mm,
                      rms_mm=c.rms_mm, mean_offset_mm=c.mean_offset_mm.tolist(),
                      rotation_deg=c.rotation_deg, rotation_axis=c.rotation_axis.tolist())


formats_router = APIRouter(prefix="/api", tags=["paths"])


@formats_router.get("/export-formats")
async def formats() -> list[dict[str, Any]]:
    """The export formats."""
    return [{"key": f.key, "title": f.title} for f in FORMATS.values()]
