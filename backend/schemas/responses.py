"""What the server answers with: the response shapes of the REST API."""

from __future__ import annotations

from datetime import datetime
from typing import Any

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    field_validator,
)

from backend.schemas.documents import PathDocument
from backend.schemas.requests import BaslerSourceSpec, CellSetupModel


class CameraInfoModel(BaseModel):
    """A camera pylon enumerates."""

    model_config = ConfigDict(from_attributes=True, title="CameraInfo")

    serial: str
    model: str
    vendor: str
    name: str
    device_class: str
    emulated: bool = Field(..., description="pylon's camera emulation, not a camera")


class CameraList(BaseModel):
    available: bool = Field(..., description="the camera SDK (pypylon) can be used here")
    reason: str = Field("", description="why not, when it cannot")
    cameras: list[CameraInfoModel] = Field(default_factory=list)
    selected: BaslerSourceSpec | None = Field(
        None, description="the camera the idle preview shows (PUT /api/camera)")


class Status(BaseModel):
    """The engine's state: the session's state (:class:`core.teach.session.SessionState`)
    read attribute by attribute, rounded for display; ``idle`` before any session."""

    model_config = ConfigDict(from_attributes=True)

    state: str = Field("idle", examples=["running"])
    reason: str = ""
    source: str = ""
    session: int = Field(0, description="counts sessions since the server started")
    frames: int = 0
    led_frames: int = 0
    laser_frames: int = 0
    dropped: int = 0
    last_problem: str = ""
    fps: float = 0.0
    timings_ms: dict[str, float] = Field(default_factory=dict)
    tracking_error_mm: float | None = None
    raw_points: int = Field(0, validation_alias="raw_count")
    path_points: int = 0
    path_length_mm: float = 0.0

    @field_validator("fps", "path_length_mm")
    @classmethod
    def _round3(cls, v: float) -> float:
        return round(v, 3)

    @field_validator("timings_ms")
    @classmethod
    def _round_timings(cls, v: dict[str, float]) -> dict[str, float]:
        return {k: round(t, 4) for k, t in v.items()}

    @field_validator("tracking_error_mm")
    @classmethod
    def _finite(cls, v: float | None) -> float | None:
        return None if v is None or not np.isfinite(v) else float(v)

    @classmethod
    def of(cls, generation: int, st: Any) -> Status:
        """The status of session number ``generation`` in state ``st`` (None: idle)."""
        status = cls() if st is None else cls.model_validate(st)
        return status.model_copy(update={"session": generation})


class PathSummary(BaseModel):
    id: int
    name: str
    notes: str
    created: datetime
    source: str
    points: int
    length_mm: float
    statistics: dict[str, Any]

    @classmethod
    def of(cls, row: Any) -> PathSummary:
        """The summary of a stored path (a database row)."""
        return cls(id=row.id, name=row.name, notes=row.notes, created=row.created,
                   source=row.source, points=row.points, length_mm=round(row.length_mm, 3),
                   statistics=row.statistics or {})


class PathDetail(PathSummary):
    document: PathDocument
    exports: list[dict[str, Any]]


class PathPage(BaseModel):
    items: list[PathSummary]
    total: int
    offset: int
    limit: int


class Comparison(BaseModel):
    deviation_mm: list[float]
    max_mm: float
    rms_mm: float
    mean_offset_mm: list[float]
    rotation_deg: float
    rotation_axis: list[float]


class RecordingInfo(BaseModel):
    path: str
    frames: int
    fps: float
    image_size: list[int]


class CellSetupVersion(BaseModel):
    version: int = Field(..., description="0: the built-in default (nothing stored yet)")
    created: datetime | None = None
    setup: CellSetupModel


class ExportPreview(BaseModel):
    filename: str
    notes: list[str]
    summary: dict[str, float]
    head: list[str] = Field(..., description="the program's first lines")
    frames: list[dict[str, Any]] = Field(
        ..., description="the targets in the workpiece frame: position_mm, quaternion_wxyz, "
                         "exact (stop)")

    @classmethod
    def of(cls, preview: Any) -> ExportPreview:
        """From the library's ``ProgramPreview`` (arrays) as JSON for REST."""
        return cls(filename=preview.filename, notes=list(preview.notes),
                   summary=preview.summary, head=list(preview.head), frames=[
                       {"position_mm": [round(float(v), 4) for v in p],
                        "quaternion_wxyz": [round(float(v), 7) for v in q], "exact": bool(e)}
                       for p, q, e in zip(preview.p_work, preview.q_wxyz, preview.exact,
                                          strict=True)])
