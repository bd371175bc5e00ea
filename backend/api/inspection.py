"""Joint inspection: the stored specifications (versioned), a path's verdict, its report
files and the SPC charts of a seam's parts."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, HTTPException, Path, Query, Request, Response
from pydantic import BaseModel, Field

from backend.api._heavy import HEAVY_RESPONSES, heavy
from backend.api._http import http_errors
from backend.api.paths import PathId
from backend.deps import Auth, DbDep
from backend.schemas import MAX_ID
from backend.schemas.inspection import (
    InlineSpec,
    InspectionReport,
    InspectionRequest,
    JointSpecModel,
    JointSpecVersion,
    ReportRequest,
    SpcReport,
)
from backend.services import inspection, library
from core.inspect import SpecError

specs_router = APIRouter(prefix="/api/specs", tags=["inspection"])
router = APIRouter(prefix="/api/paths", tags=["inspection"])
SpecId = Annotated[int, Path(ge=1, le=MAX_ID, description="id of a stored version")]


@specs_router.get("", response_model=list[JointSpecVersion])
def list_specs(db: DbDep) -> list[JointSpecVersion]:
    """Every stored joint specification, its newest version."""
    return inspection.specs(db)


@specs_router.post("", response_model=JointSpecVersion, status_code=201, dependencies=[Auth])
def create_spec(body: JointSpecModel, db: DbDep) -> JointSpecVersion:
    """Store a new specification (version 1; 409 when the name is used)."""
    with http_errors():
        return inspection.save_spec(db, body, new=True)


@specs_router.get("/presets", response_model=list[JointSpecModel])
def presets(options: Annotated[InlineSpec, Query()]) -> list[JointSpecModel]:
    """The presets at ``thickness_mm`` (default 1 mm) as specifications to store or edit:
    ISO 5817 linear misalignment B, C, D and the laser butt-weld window (its spot:
    ``spot_diameter_mm``, default 0.6). Rules of thumb: the user is responsible for the
    limits."""
    t = options.thickness_mm or 1.0
    out = []
    try:
        for kw in ({"preset": "iso5817", "level": lv} for lv in ("B", "C", "D")):
            out.append(InlineSpec(thickness_mm=t, **kw).inline_spec())
        out.append(InlineSpec(preset="laser", thickness_mm=t,
                              spot_diameter_mm=options.spot_diameter_mm or 0.6,
                              gap_fraction_of_spot=options.gap_fraction_of_spot,
                              focal_radius_mm=options.focal_radius_mm).inline_spec())
    except SpecError as exc:
        raise HTTPException(422, str(exc)) from None
    return [JointSpecModel.of(s) for s in out if s is not None]


@specs_router.get("/{spec_id}", response_model=JointSpecVersion)
def get_spec(spec_id: SpecId, db: DbDep) -> JointSpecVersion:
    with http_errors():
        return inspection.spec(db, spec_id)


@specs_router.get("/{spec_id}/versions", response_model=list[JointSpecVersion])
def spec_versions(spec_id: SpecId, db: DbDep
                  ) -> list[JointSpecVersion]:
    """Every version of this specification, newest first."""
    with http_errors():
        return inspection.spec_history(db, spec_id)


@specs_router.put("/{spec_id}", response_model=JointSpecVersion, dependencies=[Auth])
def new_spec_version(spec_id: SpecId, body: JointSpecModel,
                     db: DbDep) -> JointSpecVersion:
    """Store ``body`` as the next version of this specification (older versions stay:
    reports name the one they were judged by)."""
    with http_errors():
        return inspection.new_version(db, spec_id, body)


class ChosenSpec(BaseModel):
    spec: int | None = Field(..., ge=1, le=MAX_ID,
                             description="a stored version's id; null: none chosen")


@router.put("/{path_id}/spec", response_model=ChosenSpec, dependencies=[Auth])
def choose_spec(path_id: PathId, body: ChosenSpec, db: DbDep) -> ChosenSpec:
    """The specification this part is judged by when a request names none."""
    with http_errors():
        row = library.row(db, path_id)
        inspection.choose_spec(db, row, body.spec)
    return body


@router.get("/{path_id}/inspection", response_model=InspectionReport,
            responses=HEAVY_RESPONSES)
async def inspect_path(path_id: PathId, options: Annotated[InspectionRequest, Query()],
                       request: Request) -> InspectionReport:
    """Is this seam weldable as fitted up? Judged by the stored specification ``spec``,
    an inline one (``preset`` iso5817 / laser, or ``gap_max_mm`` / ``step_max_mm`` /
    ``offset_max_mm``, with ``thickness_mm``), or else the one chosen for the path. Per
    point pass / fail / not measured (never pass where the groove was bridged or unsure)
    with the probability of exceeding each limit; per seam go / no-go, the stretches out
    of window, coverage and statistics; with ``reference`` the offset from that path."""
    return await heavy(request, inspection.inspect, path_id, options)


@router.get("/{path_id}/spc", response_model=SpcReport, responses=HEAVY_RESPONSES)
async def seam_spc(path_id: PathId, options: Annotated[InspectionRequest, Query()],
                   request: Request) -> SpcReport:
    """The parts sharing this path's seam name (the newest 200 within 1 000 000 points
    together, oldest first; ``parts_left_out`` counts the older ones), each judged by
    the same specification, and the individuals / moving-range charts of their
    median gap and step with Cpk against the limit."""
    return await heavy(request, inspection.spc, path_id, options)


@router.get("/{path_id}/report", response_class=Response, responses={200: {"content": {
    "application/pdf": {}, "text/html": {}, "text/csv": {}, "application/json": {}}},
    **HEAVY_RESPONSES})
async def report(path_id: PathId, options: Annotated[ReportRequest, Query()],
                 request: Request) -> Response:
    """The inspection as a file (the same options as ``/inspection``): part and seam,
    operator text (``operator``), timestamps, seamteach and calibration versions, the
    specification, the verdict, the plots and the failed stretches; the HTML report adds
    the seam's SPC charts."""
    f = await heavy(request, inspection.report_file, path_id, options)
    return Response(f.content, media_type=f.media_type, headers={
        "Content-Disposition": f'attachment; filename="{f.filename}"'})
