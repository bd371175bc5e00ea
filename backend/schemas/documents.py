"""The file formats' documents (docs/formats.md) as OpenAPI schemas: they are
validated by the core's readers, the one validator of each format (its errors name the
entry and field, and other tools' extra keys are kept)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    WithJsonSchema,
)

from core.formats.jsonvalues import inline_refs
from core.formats.pathfile import MAX_POINTS as MAX_PATH_POINTS

# -- the file formats' documents (docs/formats.md) ----------------------------------
# Their schemas, for OpenAPI; they are validated by the core's readers, the one
# validator of each format (its errors name the entry and field, and other tools'
# extra keys are kept).
_Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]


class _PathPoint(BaseModel):
    model_config = ConfigDict(extra="allow")

    p: _Vec3 = Field(..., description="position (workpiece frame, mm)")
    n: _Vec3 = Field(..., description="unit surface normal, out of the material")
    t: float = Field(0.0, description="exposure time of its LED frame (s)")
    frame: int = Field(-1, description="index of the LED frame it came from")
    tangent: _Vec3 | None = Field(None, description="unit direction of travel (extra key)")
    width_mm: float | None = Field(None, description="gap width (extra key)")
    confidence: float | None = Field(None, ge=0, le=1, description="groove confidence "
                                                                    "(extra key)")
    step_mm: float | None = Field(None, description="high-low step (extra key)")


class _Detection(BaseModel):
    model_config = ConfigDict(extra="allow")

    frame: int
    valid: bool = True
    seam_px: list[Annotated[list[float], Field(min_length=2, max_length=2)]] = Field(
        default_factory=list, description="the groove in the image, [u, v] by u (px)")


class _PathDocument(BaseModel):
    """A taught path, ``seamteach-path/1`` (docs/formats.md)."""

    model_config = ConfigDict(extra="allow", title="PathDocument")

    format: str = Field(..., examples=["seamteach-path/1"])
    units: Literal["mm"] = "mm"
    frame: Literal["workpiece"] = "workpiece"
    points: list[_PathPoint] = Field(..., max_length=MAX_PATH_POINTS)
    detections: list[_Detection] = Field(default_factory=list)


class _LaserPlane(BaseModel):
    normal: _Vec3 = Field(..., description="unit normal (camera frame)")
    d: float = Field(..., description="normal · X = d (mm)")


_Matrix = list[list[float]]


class _CalibrationDocument(BaseModel):
    """The sensor calibration, ``seamteach-calibration/1`` (docs/formats.md)."""

    model_config = ConfigDict(extra="allow", title="CalibrationDocument")

    format: str = Field(..., examples=["seamteach-calibration/1"])
    image_size: Annotated[list[int], Field(min_length=2, max_length=2)] = Field(
        ..., description="[width, height] (px)")
    camera_matrix: _Matrix = Field(..., description="3×3 OpenCV camera matrix")
    dist_coeffs: list[float] = Field(..., description="OpenCV distortion, k1 k2 p1 p2 k3 …")
    laser_planes: list[_LaserPlane] = Field(default_factory=list)
    T_world_camera: _Matrix = Field(..., description="4×4 hand-eye: camera into world (mm)")


#: a ``seamteach-path/1`` document: its schema in OpenAPI, validated by the core's reader
PathDocument = Annotated[dict[str, Any], WithJsonSchema(
    inline_refs(_PathDocument.model_json_schema()))]


#: a ``seamteach-calibration/1`` document, likewise
CalibrationDocument = Annotated[dict[str, Any], WithJsonSchema(
    inline_refs(_CalibrationDocument.model_json_schema()))]
