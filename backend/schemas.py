"""Request and response bodies of the REST API (pydantic v2), with examples."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field


class SimulatedSourceSpec(BaseModel):
    kind: Literal["simulated"] = "simulated"
    workpiece: Literal["flat", "s_curve", "corner", "saddle", "lifted"] = "saddle"
    seed: int = Field(0, ge=0, le=2**31 - 1)
    realtime: bool = Field(True, description="pace frames at the frame rate")


class RecordingSourceSpec(BaseModel):
    kind: Literal["recording"]
    path: str = Field(..., min_length=1, max_length=500,
                      description="recording folder, relative to the data folder",
                      examples=["recordings/saddle-01"])


class CameraSourceSpec(BaseModel):
    kind: Literal["camera"]
    cti_file: str = Field(..., min_length=1, max_length=500,
                          description="the GenTL producer (.cti) of the camera")
    device: int = Field(0, ge=0, le=64)


class StartTeaching(BaseModel):
    model_config = ConfigDict(json_schema_extra={"examples": [
        {"source": {"kind": "simulated", "workpiece": "s_curve"}, "speed_mm_min": 2300}]})

    source: Annotated[SimulatedSourceSpec | RecordingSourceSpec | CameraSourceSpec,
                      Field(discriminator="kind")] = Field(default_factory=SimulatedSourceSpec)
    speed_mm_min: float = Field(2300.0, ge=100.0, le=20000.0)
    fps: float = Field(30.0, ge=1.0, le=200.0)
    kp: float = Field(100.0, ge=0.0, le=10000.0, description="(mm/min) per mm")
    ki: float = Field(0.01, ge=0.0, le=1000.0, description="(mm/min) per mm·update")
    spacing_mm: float = Field(1.0, ge=0.1, le=50.0)


class Status(BaseModel):
    state: str = Field(..., examples=["running"])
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
    raw_points: int = 0
    path_points: int = 0
    path_length_mm: float = 0.0


class SavePath(BaseModel):
    model_config = ConfigDict(json_schema_extra={"examples": [
        {"name": "saddle before assembly", "notes": "first teach"}]})

    name: str = Field(..., min_length=1, max_length=200, pattern=r"\S",
                      description="at least one character that is not a space")
    notes: str = Field("", max_length=10000)
    document: dict[str, Any] | None = Field(
        None, description="a seamteach-path/1 document; omitted: the current session's path")


class PatchPath(BaseModel):
    name: str | None = Field(None, min_length=1, max_length=200, pattern=r"\S")
    notes: str | None = Field(None, max_length=10000)


class PathSummary(BaseModel):
    id: int
    name: str
    notes: str
    created: datetime
    source: str
    points: int
    length_mm: float
    statistics: dict[str, Any]


class PathDetail(PathSummary):
    document: dict[str, Any]
    exports: list[dict[str, Any]]


class PathPage(BaseModel):
    items: list[PathSummary]
    total: int
    offset: int
    limit: int


class CompareRequest(BaseModel):
    reference: int = Field(..., ge=1, le=2**62, description="id of the reference path")
    other: int = Field(..., ge=1, le=2**62, description="id of the path compared with it")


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
