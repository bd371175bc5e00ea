"""Request and response bodies of the REST API (pydantic v2), with examples."""

from __future__ import annotations

import dataclasses
from datetime import datetime
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    WithJsonSchema,
    field_validator,
)
from scipy.spatial.transform import Rotation

from core.errors import FormatError
from core.export import (
    Bounds,
    CellSetup,
    ExportError,
    ExportOptions,
    Tool,
    WeldEquipment,
    WorkObject,
)
from core.export.cell import RAPID_IDENTIFIER, rapid_identifier
from core.formats.jsonvalues import inline_refs, text
from core.formats.pathfile import MAX_POINTS as MAX_PATH_POINTS
from core.sim.workpieces import WORKPIECES, canonical_name
from core.teach.sources import TRAVEL_SPEED_BOUNDS, TRAVEL_SPEED_MM_MIN

__all__ = ["MAX_PATH_POINTS"]


def _storable(v: str) -> str:
    try:
        return text(v, "text")
    except FormatError as exc:
        raise ValueError(str(exc)) from None


#: a string the database can store and give back (valid UTF-8, no NUL)
StoredStr = Annotated[str, AfterValidator(_storable)]


# -- the file formats' documents (docs/formats.md) ----------------------------------
# Their schemas, for OpenAPI; they are validated by the core's readers, the one
# validator of each format (its errors name the entry and field, and other tools'
# extra keys are kept).
_Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]


#: the largest row id: ids are the database's INTEGER (32-bit on PostgreSQL), so a larger
#: one is a 422, never a query the database refuses
MAX_ID = 2**31 - 1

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


def bounds_field(default: float, b: Bounds, **extra: Any) -> Any:
    """A pydantic ``Field`` with ``default`` and the range ``b`` (:mod:`core.bounds`)."""
    value: Any = default
    if isinstance(default, int):  # an integer field: integer bounds
        lo, hi = int(b.lo), int(b.hi)
        return Field(value, gt=lo, le=hi, **extra) if b.lo_open else \
            Field(value, ge=lo, le=hi, **extra)
    if b.lo_open:
        return Field(value, gt=b.lo, le=b.hi, allow_inf_nan=False, **extra)
    return Field(value, ge=b.lo, le=b.hi, allow_inf_nan=False, **extra)


def core_field(cls: type, name: str, **extra: Any) -> Any:
    """:func:`bounds_field` of the core dataclass field ``cls.name`` (its default and
    :class:`core.bounds.Bounds`: the one declaration of that parameter)."""
    f = next(f for f in dataclasses.fields(cls) if f.name == name)
    default: Any = f.default
    return bounds_field(default, f.metadata["bounds"], **extra)


def _workpiece(name: str) -> str:
    return canonical_name(name)  # ValueError (a 422 naming the field) for another name


#: a built-in workpiece of the simulator: the one list, core.sim.workpieces.WORKPIECES
WorkpieceName = Annotated[str, AfterValidator(_workpiece),
                          WithJsonSchema({"type": "string", "enum": list(WORKPIECES)})]


class SimulatedSourceSpec(BaseModel):
    kind: Literal["simulated"] = "simulated"
    workpiece: WorkpieceName = "saddle"
    seed: int = Field(0, ge=0, le=2**31 - 1)
    realtime: bool = Field(True, description="pace frames at the frame rate")


class RecordingSourceSpec(BaseModel):
    kind: Literal["recording"]
    path: str = Field(..., min_length=1, max_length=500,
                      description="recording folder, relative to the data folder",
                      examples=["recordings/saddle-01"])


class CameraSourceSpec(BaseModel):
    """A GenICam camera through harvesters (experimental: never run against a camera);
    the GenTL producer is the server's (``SEAMTEACH_GENTL_PRODUCER``), never a path a
    client names (a producer is a library the server would load)."""

    model_config = ConfigDict(extra="forbid")

    kind: Literal["camera"]
    device: int = Field(0, ge=0, le=64, description="index among the producer's devices")


class BaslerSourceSpec(BaseModel):
    """A Basler camera through pylon (``seamteach[basler]``); its exposures and gain are
    also the idle preview's (``PUT /api/camera``)."""

    model_config = ConfigDict(json_schema_extra={"examples": [
        {"kind": "basler", "serial": "0815-0000", "exposure_led_us": 2000,
         "exposure_laser_us": 500, "gain_db": 0}]})

    kind: Literal["basler"] = "basler"
    serial: str | None = Field(None, pattern=r"^[A-Za-z0-9._-]{1,64}$",
                               description="the camera's serial number (GET /api/cameras);"
                                           " omitted: the first camera")
    pixel_format: Literal["Mono8", "Mono12", "Mono16"] = "Mono8"
    exposure_led_us: float = Field(2000.0, ge=10.0, le=1_000_000.0,
                                   description="exposure of the LED frames (µs)")
    exposure_laser_us: float = Field(500.0, ge=10.0, le=1_000_000.0,
                                     description="exposure of the laser frames (µs)")
    gain_db: float = Field(0.0, ge=0.0, le=48.0)
    trigger: Literal["free_run", "hardware"] = Field(
        "free_run", description="free run at the session's fps, or a frame per rising edge "
        "on trigger_line (e.g. from the stage's encoder)")
    trigger_line: Literal["Line1", "Line3", "Line4"] = "Line1"
    lights: Literal["sequencer", "line_status"] = Field(
        "sequencer", description="how each frame names its light: the camera's sequencer "
        "set (LED on Line2, laser on Line3), or the LED's on signal wired into led_line")
    led_line: int = Field(3, ge=1, le=4, description="line_status: the input line that is "
                          "high while the LED is on")
    timeout_s: float = Field(2.0, ge=0.1, le=60.0,
                             description="a grab that waits longer ends the session")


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


class StartTeaching(BaseModel):
    model_config = ConfigDict(json_schema_extra={"examples": [
        {"source": {"kind": "simulated", "workpiece": "s_curve"},
         "speed_mm_min": TRAVEL_SPEED_MM_MIN}]})

    source: Annotated[
        SimulatedSourceSpec | RecordingSourceSpec | BaslerSourceSpec | CameraSourceSpec,
        Field(discriminator="kind")] = Field(default_factory=SimulatedSourceSpec)
    speed_mm_min: float = bounds_field(TRAVEL_SPEED_MM_MIN, TRAVEL_SPEED_BOUNDS,
                                       description="the stage's travel speed")
    fps: float = Field(30.0, ge=1.0, le=200.0)
    kp: float = Field(100.0, ge=0.0, le=10000.0, description="(mm/min) per mm")
    ki: float = Field(0.01, ge=0.0, le=1000.0, description="(mm/min) per mm·update")
    spacing_mm: float = Field(1.0, ge=0.1, le=50.0)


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


class SavePath(BaseModel):
    model_config = ConfigDict(json_schema_extra={"examples": [
        {"name": "saddle before assembly", "notes": "first teach"}]})

    name: StoredStr = Field(..., min_length=1, max_length=200, pattern=r"\S",
                            description="at least one character that is not a space")
    notes: StoredStr = Field("", max_length=10000)
    document: PathDocument | None = Field(
        None, description="a seamteach-path/1 document; omitted: the current session's path")
    replace: bool = Field(False, description="a path of this name exists: give it this "
                          "document (same id, export history kept); without it a name "
                          "already used is refused (409, with a free name proposed)")


class PatchPath(BaseModel):
    name: StoredStr | None = Field(None, min_length=1, max_length=200, pattern=r"\S")
    notes: StoredStr | None = Field(None, max_length=10000)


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


class CompareRequest(BaseModel):
    reference: int = Field(..., ge=1, le=MAX_ID, description="id of the reference path")
    other: int = Field(..., ge=1, le=MAX_ID, description="id of the path compared with it")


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


# -- robot cell and program export ---------------------------------------------------
Finite = Annotated[float, Field(allow_inf_nan=False)]
Vec3 = Annotated[list[Annotated[float, Field(allow_inf_nan=False, ge=-1e6, le=1e6)]],
                 Field(min_length=3, max_length=3)]


class Pose(BaseModel):
    """A rigid pose: ``position_mm`` and ``rpy_deg`` — fixed X-Y-Z angles,
    R = Rz(rz)·Ry(ry)·Rx(rx) (FANUC's W, P, R)."""

    model_config = ConfigDict(extra="forbid")

    position_mm: Vec3 = Field(default_factory=lambda: [0.0, 0.0, 0.0])
    rpy_deg: Annotated[list[Annotated[float, Field(allow_inf_nan=False, ge=-360, le=360)]],
                       Field(min_length=3, max_length=3)] = Field(
        default_factory=lambda: [0.0, 0.0, 0.0])

    def matrix(self) -> np.ndarray:
        """T (4×4, mm)."""
        T = np.eye(4)
        T[:3, :3] = Rotation.from_euler("xyz", self.rpy_deg, degrees=True).as_matrix()
        T[:3, 3] = self.position_mm
        return T


class ToolModel(BaseModel):
    model_config = ConfigDict(extra="forbid")

    tcp: Pose = Field(default_factory=lambda: Pose(position_mm=[0.0, 0.0, 300.0]),
                      description="the torch TCP in the flange frame (z along the torch)")
    mass_kg: float = core_field(Tool, "mass_kg")
    cog_mm: Vec3 = Field(default_factory=lambda: list(Tool().cog_mm))
    number: int = core_field(Tool, "number", description="FANUC UT, KUKA TOOL_DATA, Yaskawa "
                                                         "TOOL")

    def to_core(self) -> Tool:
        return Tool(T_flange_tcp=self.tcp.matrix(), **self.model_dump(exclude={"tcp"}))


class WorkObjectModel(BaseModel):
    model_config = ConfigDict(extra="forbid")

    pose: Pose = Field(default_factory=Pose,
                       description="the workpiece frame in the robot base (T_base_workpiece)")
    number: int = core_field(WorkObject, "number", description="FANUC UF, KUKA BASE_DATA, "
                                                               "Yaskawa USER")

    def to_core(self) -> WorkObject:
        return WorkObject(T_base_workpiece=self.pose.matrix(), number=self.number)


def _rapid(value: str) -> str:
    try:
        return rapid_identifier(value, "a RAPID name")
    except ExportError as exc:
        raise ValueError(str(exc)) from None


#: a name written into an ABB program as code (core.export.cell.rapid_identifier)
RapidName = Annotated[str, Field(pattern=f"^{RAPID_IDENTIFIER}$"), AfterValidator(_rapid)]


class WeldModel(BaseModel):
    model_config = ConfigDict(extra="forbid")

    abb_seamdata: RapidName = "seam1"
    abb_welddata: RapidName = "weld1"
    fanuc_schedule: int = core_field(WeldEquipment, "fanuc_schedule")
    yaskawa_condition: int = core_field(WeldEquipment, "yaskawa_condition")
    digital_output: int = core_field(WeldEquipment, "digital_output",
                                     description="KUKA $OUT / UR digital out")


ExportFormat = Literal["json", "csv", "abb", "kuka", "fanuc", "yaskawa", "urscript", "gcode",
                       "gcode5"]


class CellSetupModel(BaseModel):
    """The robot cell every export uses (stored, versioned: ``GET/PUT /api/cell``)."""

    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [
        {"tool": {"tcp": {"position_mm": [0, 0, 380], "rpy_deg": [0, 20, 0]}, "mass_kg": 4.2,
                  "number": 1},
         "work_object": {"pose": {"position_mm": [800, -150, 420], "rpy_deg": [0, 0, 35]},
                         "number": 1},
         "home_joints_deg": [0, -30, 60, 0, 60, 0]}]})

    tool: ToolModel = Field(default_factory=ToolModel)
    work_object: WorkObjectModel = Field(default_factory=WorkObjectModel)
    home_joints_deg: Annotated[list[Annotated[float, Field(allow_inf_nan=False, ge=-720,
                                                           le=720)]],
                               Field(min_length=6, max_length=6)] | None = None
    approach_speed_mm_s: float = core_field(CellSetup, "approach_speed_mm_s")
    joint_speed_percent: float = core_field(CellSetup, "joint_speed_percent")
    reorient_speed_deg_s: float = core_field(CellSetup, "reorient_speed_deg_s")
    weld: WeldModel = Field(default_factory=WeldModel)
    kuka_tool_direction: Literal["X", "Z"] = "X"
    fanuc_cnt: int = core_field(CellSetup, "fanuc_cnt")
    yaskawa_pl: int = core_field(CellSetup, "yaskawa_pl")
    max_points: dict[Literal["fanuc", "yaskawa"], Annotated[int, Field(ge=10, le=1_000_000)]] \
        = Field(default_factory=dict, description="a controller's limit of positions per "
                                                  "program (split into called parts)")
    controllers: dict[ExportFormat, Annotated[StoredStr, Field(max_length=100)]] = Field(
        default_factory=dict, description="the controller model per format (header)")

    def to_core(self) -> CellSetup:
        """The core's cell (its own checks run again: one declaration of each range)."""
        rest = self.model_dump(exclude={"tool", "work_object", "weld", "home_joints_deg"})
        return CellSetup(tool=self.tool.to_core(), work_object=self.work_object.to_core(),
                         weld=WeldEquipment(**self.weld.model_dump()),
                         home_joints_deg=None if self.home_joints_deg is None
                         else tuple(self.home_joints_deg), **rest)


class CellSetupVersion(BaseModel):
    version: int = Field(..., description="0: the built-in default (nothing stored yet)")
    created: datetime | None = None
    setup: CellSetupModel


class ExportRequest(BaseModel):
    """The options of a program export, shared by REST (query parameters), the console
    and the CLI."""

    model_config = ConfigDict(extra="forbid")

    format: ExportFormat = Field("json", description="see GET /api/export-formats")
    name: StoredStr | None = Field(None, max_length=100)
    # defaults and ranges: declared once, in core.export.ExportOptions
    speed_mm_s: float = core_field(ExportOptions, "speed_mm_s", description="weld speed")
    work_deg: float = core_field(ExportOptions, "work_deg")
    travel_deg: float = core_field(ExportOptions, "travel_deg", description="push > 0")
    approach_mm: float = core_field(ExportOptions, "approach_mm")
    chord_tolerance_mm: float = core_field(ExportOptions, "chord_tolerance_mm",
                                           description="position tolerance of the motion")
    orientation_tolerance_deg: float = core_field(ExportOptions, "orientation_tolerance_deg")
    weld: bool = Field(False, description="switch the arc on (default: a dry run)")

    def options(self, default_name: str, cell: CellSetup, cell_version: int | None = None
                ) -> ExportOptions:
        """The core's export options (ExportError naming the field)."""
        return ExportOptions(
            name=self.name or default_name, speed_mm_s=self.speed_mm_s, work_deg=self.work_deg,
            travel_deg=self.travel_deg, approach_mm=self.approach_mm,
            chord_tolerance_mm=self.chord_tolerance_mm,
            orientation_tolerance_deg=self.orientation_tolerance_deg, weld=self.weld,
            cell=cell, cell_version=cell_version)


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


def first_error(exc: ValidationError) -> str:
    """A validation error as one line naming the field."""
    e = exc.errors()[0]
    return f"{'.'.join(str(x) for x in e['loc'])}: {e['msg']}"


def option_error(exc: ValidationError, options: dict[str, str]) -> str:
    """A validation error as one line naming the command-line option (``options``: the
    model's dotted field → the option) where it has one."""
    e = exc.errors()[0]
    loc = ".".join(str(x) for x in e["loc"] if str(x) not in ("simulated",))
    return f"{options.get(loc, loc)}: {e['msg']}"
