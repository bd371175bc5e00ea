"""What the server answers with: the response shapes of the REST API."""

from __future__ import annotations

import dataclasses
import math
import typing
from datetime import datetime
from typing import Annotated, Any, Literal, Self

import numpy as np
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    create_model,
    field_validator,
)

from backend.schemas.documents import PathDocument
from backend.schemas.requests import BaslerSourceSpec, CellSetupModel, Pose
from core.teach.session import SessionState


class CameraInfoModel(BaseModel):
    """A camera pylon enumerates."""

    model_config = ConfigDict(from_attributes=True, title="CameraInfo")

    serial: str
    model: str
    vendor: str
    name: str
    device_class: str
    emulated: bool = Field(..., description="pylon's camera emulation, not a camera")


class Prepared(BaseModel):
    """The answer to ``POST /api/teach/prepare``."""

    prepared: bool = Field(..., description="built ahead in the spare sensor process (a "
                           "simulated twin); false: nothing to build ahead for this source")


class CameraList(BaseModel):
    available: bool = Field(..., description="the camera SDK (pypylon) can be used here")
    reason: str = Field("", description="why not, when it cannot")
    cameras: list[CameraInfoModel] = Field(default_factory=list)
    selected: BaslerSourceSpec | None = Field(
        None, description="the camera the idle preview shows (PUT /api/camera)")


class KernelStatus(BaseModel):
    """The vision kernels' preparation (core.teach.kernels): a session starts once it has
    ended (``ready``, or ``failed``: then they compile on first use)."""

    state: Literal["waiting", "preparing", "ready", "failed"] = Field(
        "waiting", description="waiting: not prepared (they compile on first use)")
    done: int = Field(0, description="kernels compiled so far")
    total: int = Field(0, description="kernels in all (0 until counted)")
    text: str = Field("", examples=["preparing the vision kernels 12/73"])


class _StatusBase(BaseModel):
    """What the status adds to the session's own figures: the session's number, the
    points and length so far (SessionState's properties) and the kernels' preparation."""

    model_config = ConfigDict(from_attributes=True)

    session: int = Field(0, description="counts sessions since the server started")
    raw_points: int = Field(0, validation_alias="raw_count")
    path_points: int = 0
    path_length_mm: float = 0.0
    kernels: KernelStatus = Field(default_factory=KernelStatus)

    @field_validator("fps", "path_length_mm", check_fields=False)
    @classmethod
    def _round3(cls, v: float) -> float:
        return round(v, 3)

    @field_validator("timings_ms", check_fields=False)
    @classmethod
    def _round_timings(cls, v: dict[str, float]) -> dict[str, float]:
        return {k: round(t, 4) for k, t in v.items()}

    @classmethod
    def of(cls, generation: int, st: Any) -> Self:
        """The status of session number ``generation`` in state ``st`` (None: idle)."""
        status = cls() if st is None else cls.model_validate(st)
        return status.model_copy(update={"session": generation})


def _known(v: Any) -> Any:
    return None if isinstance(v, float) and not np.isfinite(v) else v


#: a figure that may not be known (NaN in the core): None in JSON
MaybeKnown = Annotated[float | None, BeforeValidator(_known)]


def _session_figures() -> dict[str, Any]:
    """The scalar fields of :class:`core.teach.session.SessionState` (text, counts,
    figures, the stage timings) with their types and defaults — declared there once; a
    figure whose default is NaN ("not known") is ``None`` here (JSON has no NaN)."""
    hints = typing.get_type_hints(SessionState)
    out: dict[str, Any] = {}
    for f in dataclasses.fields(SessionState):
        hint = hints[f.name]
        if hint not in (str, int, float) and hint != dict[str, float]:
            continue  # images, detections, arrays, the path: not the status's
        default: Any = f.default
        if f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        if isinstance(default, float) and math.isnan(default):
            out[f.name] = (MaybeKnown, None)
        else:
            out[f.name] = (hint, default)
    return out


#: the engine's state: the session's state (:class:`core.teach.session.SessionState`,
#: its scalar fields read attribute by attribute, rounded for display) and what
#: :class:`_StatusBase` adds; ``idle`` before any session
Status = create_model("Status", __base__=_StatusBase, __module__=__name__,
                      __doc__="The engine's state: the session's figures "
                      "(core.teach.session.SessionState) and what the server adds; "
                      "idle before any session.", **_session_figures())


class StageStatusModel(BaseModel):
    """The link to the cell's PLC (``GET /api/stage``, the Cell tab). Positions in mm (the
    stage's sx = cross, sy = travel), latencies in ms (null: not known yet)."""

    configured: bool
    endpoint: str = ""
    security: str = ""
    connected: bool = False
    fault: str = Field("", description="what ended the link's last session ('' none)")
    error: str = Field("", description="why the last connect failed ('' it did not)")
    cross_mm: float | None = None
    travel_mm: float | None = None
    ready: bool = False
    homed: bool = False
    estop: bool = False
    latency_median_ms: float | None = Field(None, description="frame → setpoint")
    latency_p99_ms: float | None = None
    certificate: str = Field("", description="the SHA-256 thumbprint of the certificate "
                                             "the PLC presented")
    certificate_trusted: bool = False
    certificate_first_use: bool = False
    certificate_pinned: str = Field("", description="the thumbprint trusted before, when "
                                                    "the PLC presents another")


class PlcServerStatus(BaseModel):
    """seamteach's OPC UA server for the PLC (``GET /api/plc``, the Cell tab)."""

    serving: bool
    endpoint: str = ""
    state: str = ""
    error: str = ""
    clients: int = 0
    jobs: int = 0


class PathSummary(BaseModel):
    id: int
    name: str
    notes: str
    created: datetime
    source: str
    points: int
    length_mm: float
    statistics: dict[str, Any]
    seam: str = Field("", description="the seam this part is one of (SPC)")
    spec_id: int | None = Field(None, description="the joint specification chosen for it")
    calibration_version: int | None = Field(None, description="the stored calibration "
                                            "version it was taught with")

    @classmethod
    def of(cls, row: Any) -> PathSummary:
        """The summary of a stored path (a database row)."""
        return cls(id=row.id, name=row.name, notes=row.notes, created=row.created,
                   source=row.source, points=row.points, length_mm=round(row.length_mm, 3),
                   statistics=row.statistics or {}, seam=row.seam or "",
                   spec_id=row.spec_id, calibration_version=row.calibration_version)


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


class RobotInfo(BaseModel):
    """A robot model the program check knows (``GET /api/robots``)."""

    key: str
    available: bool = Field(..., description="it loads on this server")
    reason: str | None = Field(None, description="why not, when not")
    title: str | None = None
    controller: str | None = Field(None, description="the export format its controller "
                                   "runs (null: any robot format, a user URDF)")
    analytic: bool | None = Field(None, description="inverse kinematics: every branch "
                                  "analytic (else numeric, seeded)")
    joint_limits_deg: list[list[float]] | None = Field(None, description="the model's "
                                                       "(the cell setup may override)")
    joint_speeds_deg_s: list[float] | None = None
    meshes: bool | None = Field(None, description="the console draws the maker's meshes")


class TargetCheck(BaseModel):
    index: int = Field(..., description="the target's index in the program")
    position_mm: list[float] = Field(..., description="the target, workpiece frame")
    joints_deg: list[float] | None = Field(..., description="the checked joint solution "
                                                            "(null: out of reach)")
    flags: list[str] = Field(..., description="of the move arriving at the target: "
                             "unreachable, joint_limit, singular, configuration_change, "
                             "joint_speed")


class StretchCheck(BaseModel):
    flag: str
    from_mm: float = Field(..., description="along the seam from its first target")
    to_mm: float
    first_target: int
    last_target: int
    worst: float
    unit: str


class WorstMargins(BaseModel):
    joint_limit_deg: float | None = Field(..., description="the closest any joint came to "
                                          "its limit (negative: past it)")
    joint_limit_joint: int
    wrist_deg: float | None = Field(..., description="wrist axes 4 and 6 from parallel")
    elbow_deg: float | None = Field(..., description="the elbow from stretched")
    shoulder_mm: float | None = Field(..., description="the wrist point from the shoulder "
                                      "singularity")
    joint_speed_ratio: float = Field(..., description="the fastest joint / its maximum")
    joint_speed_joint: int
    unreachable_samples: int
    configuration_changes: int

    @classmethod
    def of(cls, m: Any) -> WorstMargins:
        def num(v: float) -> float | None:
            return None if not np.isfinite(v) else round(float(v), 4)

        return cls(joint_limit_deg=num(m.joint_limit_deg), joint_limit_joint=m.joint_limit_joint,
                   wrist_deg=num(m.wrist_deg), elbow_deg=num(m.elbow_deg),
                   shoulder_mm=num(m.shoulder_mm),
                   joint_speed_ratio=round(float(m.joint_speed_ratio), 4),
                   joint_speed_joint=m.joint_speed_joint,
                   unreachable_samples=m.unreachable_samples,
                   configuration_changes=m.configuration_changes)


class PlacementSuggestion(BaseModel):
    rotation_deg: float = Field(..., description="turn the work object about the vertical "
                                "(base z) through the seam's middle")
    work_object_pose: Pose = Field(..., description="the new work object pose (cell setup "
                                   "work_object.pose)")
    removes: list[str]
    flags_left: list[str]
    worst: WorstMargins


class ProgramCheckReport(BaseModel):
    """Can the robot run the program: per target, per stretch, the worst margins."""

    robot: str
    title: str
    format: str
    ok: bool = Field(..., description="no flag anywhere along the motion")
    flags: list[str]
    samples: int = Field(..., description="poses of the controller's motion checked "
                         "(≤ 1 mm / 1° apart)")
    cycle_time_s: float
    weld_time_s: float
    worst: WorstMargins
    targets: list[TargetCheck]
    stretches: list[StretchCheck]
    suggestion: PlacementSuggestion | None
    configurations_written: bool = Field(..., description="the export writes the checked "
                                         "arm configuration (ABB confdata, KUKA S/T, FANUC "
                                         "CONFIG, UR start joints)")

    @classmethod
    def of(cls, check: Any, fmt: str, p_targets: Any, written: bool) -> ProgramCheckReport:
        s = check.suggestion
        return cls(
            robot=check.robot, title=check.title, format=fmt, ok=check.ok,
            flags=list(check.flags), samples=len(check.samples),
            cycle_time_s=check.cycle_time_s, weld_time_s=round(check.weld_time_s, 3),
            worst=WorstMargins.of(check.margins),
            targets=[TargetCheck(index=v.index, position_mm=[round(float(x), 4) for x in p],
                                 joints_deg=None if v.joints_deg is None else
                                 [round(x, 4) for x in v.joints_deg], flags=list(v.flags))
                     for v, p in zip(check.targets, p_targets, strict=True)],
            stretches=[StretchCheck(**dataclasses.asdict(x)) for x in check.stretches],
            suggestion=None if s is None else PlacementSuggestion(
                rotation_deg=s.rotation_deg, work_object_pose=Pose.of_matrix(
                    s.T_base_workpiece), removes=list(s.removes),
                flags_left=list(s.flags_left), worst=WorstMargins.of(s.margins)),
            configurations_written=written)


class ExportPreview(BaseModel):
    filename: str
    notes: list[str]
    summary: dict[str, float]
    head: list[str] = Field(..., description="the program's first lines")
    frames: list[dict[str, Any]] = Field(
        ..., description="the targets in the workpiece frame: position_mm, quaternion_wxyz, "
                         "exact (stop)")
    check: ProgramCheckReport | None = Field(
        None, description="the program check on the cell setup's robot; null: no robot in "
                          "the cell setup, or the format is not its controller's")

    @classmethod
    def of(cls, preview: Any) -> ExportPreview:
        """From the library's ``ProgramPreview`` (arrays) as JSON for REST."""
        return cls(filename=preview.filename, notes=list(preview.notes),
                   summary=preview.summary, head=list(preview.head), frames=[
                       {"position_mm": [round(float(v), 4) for v in p],
                        "quaternion_wxyz": [round(float(v), 7) for v in q], "exact": bool(e)}
                       for p, q, e in zip(preview.p_work, preview.q_wxyz, preview.exact,
                                          strict=True)],
                   check=None if preview.check is None else ProgramCheckReport.of(
                       preview.check, preview.format, preview.p_work,
                       preview.check.configurations is not None))


class CalibrationVersion(BaseModel):
    """A stored calibration version: who stored it and when, whether it is the one in
    use, its residuals and uncertainty (the calibration's own keys); with ``detail`` the
    document and how it differs from the version in use."""

    version: int
    created: datetime
    author: str
    note: str
    active: bool
    activated: datetime | None
    fingerprint: str
    quality: dict[str, Any]
    change: dict[str, Any] | None = Field(None, description="against the version in use: "
                                          "focal_pct, principal_px, plane_deg, plane_mm, "
                                          "hand_eye_deg, hand_eye_mm")
    document: dict[str, Any] | None = None
