"""What clients send: the request bodies and query models of the REST API, also the
console's and the CLI's (one model per concept for every entry point)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    field_validator,
)
from scipy.spatial.transform import Rotation

from backend.schemas.documents import PathDocument
from backend.schemas.fields import (
    MAX_ID,
    ExportFormat,
    RapidName,
    StoredStr,
    Vec3,
    WorkpieceName,
    bounds_field,
    core_field,
)
from core.export import (
    CellSetup,
    ExportOptions,
    Tool,
    WeldEquipment,
    WorkObject,
)
from core.export.cell import ROBOT_MODELS, RobotSetup
from core.formats.nodemap import NodeMap
from core.teach.path import PathParams
from core.teach.sources import (
    FRAME_RATE_BOUNDS,
    FRAME_RATE_FPS,
    TRAVEL_SPEED_BOUNDS,
    TRAVEL_SPEED_MM_MIN,
)
from core.teach.tracking import TrackingParams


class SimulatedSourceSpec(BaseModel):
    kind: Literal["simulated"] = "simulated"
    workpiece: WorkpieceName = "saddle"
    seed: int = Field(0, ge=0, le=2**31 - 1)
    realtime: bool = Field(True, description="pace frames at the frame rate")
    stage: Literal["twin", "opcua"] = Field(
        "twin", description="twin: the simulated stage in process; opcua: the cell's PLC "
        "moves the stage over OPC UA (SEAMTEACH_STAGE_ENDPOINT) and the twin's camera "
        "renders at the PLC's latched axis positions (in real time, at its trigger clock)")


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


class StartTeaching(BaseModel):
    model_config = ConfigDict(json_schema_extra={"examples": [
        {"source": {"kind": "simulated", "workpiece": "s_curve"},
         "speed_mm_min": TRAVEL_SPEED_MM_MIN}]})

    source: Annotated[
        SimulatedSourceSpec | RecordingSourceSpec | BaslerSourceSpec | CameraSourceSpec,
        Field(discriminator="kind")] = Field(default_factory=SimulatedSourceSpec)
    speed_mm_min: float = bounds_field(TRAVEL_SPEED_MM_MIN, TRAVEL_SPEED_BOUNDS,
                                       description="the stage's travel speed")
    fps: float = bounds_field(FRAME_RATE_FPS, FRAME_RATE_BOUNDS, description="frames/s")
    kp: float = core_field(TrackingParams, "kp")
    ki: float = core_field(TrackingParams, "ki")
    spacing_mm: float = core_field(PathParams, "spacing_mm")


class SavePath(BaseModel):
    model_config = ConfigDict(json_schema_extra={"examples": [
        {"name": "saddle before assembly", "notes": "first teach"}]})

    name: StoredStr = Field(..., min_length=1, max_length=200, pattern=r"\S",
                            description="at least one character that is not a space")
    notes: StoredStr = Field("", max_length=10000)
    document: PathDocument | None = Field(
        None, description="a seamteach-path/1 document; omitted: the current session's path")
    seam: StoredStr | None = Field(None, min_length=1, max_length=200, pattern=r"\S",
                                   description="the seam this part is one of: parts of "
                                   "a seam are charted together (default: the name)")
    replace: bool = Field(False, description="a path of this name exists: give it this "
                          "document (same id, export history kept); without it a name "
                          "already used is refused (409, with a free name proposed)")


class PatchPath(BaseModel):
    name: StoredStr | None = Field(None, min_length=1, max_length=200, pattern=r"\S")
    notes: StoredStr | None = Field(None, max_length=10000)
    seam: StoredStr | None = Field(None, min_length=1, max_length=200, pattern=r"\S",
                                   description="the seam this part is one of (SPC)")


class CompareRequest(BaseModel):
    reference: int = Field(..., ge=1, le=MAX_ID, description="id of the reference path")
    other: int = Field(..., ge=1, le=MAX_ID, description="id of the path compared with it")


class Pose(BaseModel):
    """A rigid pose: ``position_mm`` and ``rpy_deg`` — fixed X-Y-Z angles,
    R = Rz(rz)·Ry(ry)·Rx(rx) (FANUC's W, P, R)."""

    model_config = ConfigDict(extra="forbid")

    position_mm: Vec3 = Field(default_factory=lambda: [0.0, 0.0, 0.0])
    rpy_deg: Annotated[list[Annotated[float, Field(allow_inf_nan=False, ge=-360, le=360)]],
                       Field(min_length=3, max_length=3)] = Field(
        default_factory=lambda: [0.0, 0.0, 0.0])

    @classmethod
    def of_matrix(cls, T: np.ndarray) -> Pose:
        """The pose of T (4×4, mm)."""
        rpy = Rotation.from_matrix(T[:3, :3]).as_euler("xyz", degrees=True)
        return cls(position_mm=[round(float(v), 4) for v in T[:3, 3]],
                   rpy_deg=[round(float(v), 6) for v in rpy])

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


class WeldModel(BaseModel):
    model_config = ConfigDict(extra="forbid")

    abb_seamdata: RapidName = "seam1"
    abb_welddata: RapidName = "weld1"
    fanuc_schedule: int = core_field(WeldEquipment, "fanuc_schedule")
    yaskawa_condition: int = core_field(WeldEquipment, "yaskawa_condition")
    digital_output: int = core_field(WeldEquipment, "digital_output",
                                     description="KUKA $OUT / UR digital out")


RobotName = Literal["ur5e", "ur10e", "kr16_2", "irb140", "urdf"]
assert set(RobotName.__args__) == set(ROBOT_MODELS)  # type: ignore[attr-defined]
_Angle = Annotated[float, Field(allow_inf_nan=False, ge=-720, le=720)]


class RobotModelSetup(BaseModel):
    """The robot the program check runs (``GET /api/robots`` lists the models): none by
    default; limits and speeds override the model's."""

    model_config = ConfigDict(extra="forbid")

    model: Literal[RobotName, ""] = Field(
        "", description='the robot model ("" none: no check, the controller picks the arm '
                        'configuration; "urdf": the server\'s SEAMTEACH_ROBOT_URDF)')
    joint_limits_deg: Annotated[list[Annotated[list[_Angle], Field(min_length=2,
                                                                   max_length=2)]],
                                Field(min_length=6, max_length=6)] | None = Field(
        None, description="6 [low, high] pairs (default: the model's)")
    joint_speeds_deg_s: Annotated[list[Annotated[float, Field(gt=0, le=3600,
                                                              allow_inf_nan=False)]],
                                  Field(min_length=6, max_length=6)] | None = Field(
        None, description="6 maximum joint speeds (default: the model's)")
    limit_margin_deg: float = core_field(RobotSetup, "limit_margin_deg")
    singularity_margin_deg: float = core_field(RobotSetup, "singularity_margin_deg")
    shoulder_margin_mm: float = core_field(RobotSetup, "shoulder_margin_mm")
    acceleration_mm_s2: float = core_field(RobotSetup, "acceleration_mm_s2")

    def to_core(self) -> RobotSetup:
        d = self.model_dump()
        if d["joint_limits_deg"] is not None:
            d["joint_limits_deg"] = tuple(tuple(v) for v in d["joint_limits_deg"])
        if d["joint_speeds_deg_s"] is not None:
            d["joint_speeds_deg_s"] = tuple(d["joint_speeds_deg_s"])
        return RobotSetup(**d)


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
    robot: RobotModelSetup = Field(default_factory=RobotModelSetup)
    stage_node_map: dict[str, Any] | None = Field(
        None, description="the stage's node map over OPC UA (seamteach-nodemap/1, "
        "docs/formats.md); null: the simulated PLC's (seamteach sim-plc)")

    @field_validator("stage_node_map")
    @classmethod
    def _node_map(cls, v: dict[str, Any] | None) -> dict[str, Any] | None:
        return None if v is None else NodeMap.from_dict(v, "stage_node_map").to_dict()

    def node_map(self) -> NodeMap | None:
        """The stage's node map (None: the simulated PLC's)."""
        return None if self.stage_node_map is None else NodeMap.from_dict(self.stage_node_map)

    def to_core(self) -> CellSetup:
        """The core's cell (its own checks run again: one declaration of each range)."""
        rest = self.model_dump(exclude={"tool", "work_object", "weld", "home_joints_deg",
                                        "robot", "stage_node_map"})
        return CellSetup(tool=self.tool.to_core(), work_object=self.work_object.to_core(),
                         weld=WeldEquipment(**self.weld.model_dump()),
                         robot=self.robot.to_core(),
                         home_joints_deg=None if self.home_joints_deg is None
                         else tuple(self.home_joints_deg), **rest)


class ExportRequest(BaseModel):
    """The options of a program export, shared by REST (query parameters), the console
    and the CLI."""

    model_config = ConfigDict(extra="forbid")

    format: ExportFormat = Field("json", description="see GET /api/export-formats")
    name: StoredStr | None = Field(None, max_length=100)
    # defaults and ranges: declared once, in core.export.ExportOptions
    speed_mm_s: float = core_field(ExportOptions, "speed_mm_s")
    work_deg: float = core_field(ExportOptions, "work_deg")
    travel_deg: float = core_field(ExportOptions, "travel_deg")
    approach_mm: float = core_field(ExportOptions, "approach_mm")
    chord_tolerance_mm: float = core_field(ExportOptions, "chord_tolerance_mm")
    orientation_tolerance_deg: float = core_field(ExportOptions, "orientation_tolerance_deg")
    weld: bool = core_field(ExportOptions, "weld")

    def options(self, default_name: str, cell: CellSetup, cell_version: int | None = None
                ) -> ExportOptions:
        """The core's export options (ExportError naming the field)."""
        return ExportOptions(
            name=self.name or default_name, speed_mm_s=self.speed_mm_s, work_deg=self.work_deg,
            travel_deg=self.travel_deg, approach_mm=self.approach_mm,
            chord_tolerance_mm=self.chord_tolerance_mm,
            orientation_tolerance_deg=self.orientation_tolerance_deg, weld=self.weld,
            cell=cell, cell_version=cell_version)


class CheckRequest(ExportRequest):
    """An export's options and the robot to check its program on (default: the cell
    setup's robot)."""

    format: ExportFormat = Field("urscript", description="a robot program format")
    robot: RobotName | None = Field(None, description="default: the cell setup's robot")
