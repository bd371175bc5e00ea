"""Joint inspection's models, shared by REST, the console, the CLI and the reports: the
joint specification (stored and versioned, or given inline), the inspection's options,
and the inspection report with its traceability fields and the SPC chart across parts."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from backend.schemas.fields import MAX_ID, StoredStr
from core.inspect import (
    STATES,
    ControlChart,
    JointSpec,
    Limit,
    PathInspection,
    SpecError,
    iso5817_misalignment,
    laser_butt_window,
)
from core.inspect.spec import (
    CAP_BOUNDS,
    COEFFICIENT_BOUNDS,
    CONSTANT_BOUNDS,
    QUANTITIES,
    THICKNESS_BOUNDS,
)

Quantity = Literal["gap", "step", "offset"]
Preset = Literal["iso5817", "laser"]
Level = Literal["B", "C", "D"]

#: every report says so, as the README does
DISCLAIMER = ("The presets are rules of thumb quoted from ISO 5817 and the laser welding "
              "literature; the user is responsible for the limits a joint is judged by.")


class LimitModel(BaseModel):
    """coefficient·t + constant_mm, at most cap_mm."""

    model_config = ConfigDict(extra="forbid")

    coefficient: float = Field(0.0, ge=COEFFICIENT_BOUNDS.lo, le=COEFFICIENT_BOUNDS.hi,
                               allow_inf_nan=False)
    constant_mm: float = Field(0.0, ge=CONSTANT_BOUNDS.lo, le=CONSTANT_BOUNDS.hi,
                               allow_inf_nan=False)
    cap_mm: float | None = Field(None, gt=CAP_BOUNDS.lo, le=CAP_BOUNDS.hi,
                                 allow_inf_nan=False)


class JointSpecModel(BaseModel):
    """A joint specification: sheet thickness, process, and the limits of the gap width,
    the high-low step and the seam's offset from the reference (any of them)."""

    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [
        {"name": "door 1 mm laser", "thickness_mm": 1.0, "process": "laser welding",
         "limits": {"gap": {"coefficient": 0.1, "cap_mm": 0.08},
                    "step": {"coefficient": 0.1}}}]})

    name: StoredStr = Field(..., min_length=1, max_length=200, pattern=r"\S")
    thickness_mm: float = Field(..., ge=THICKNESS_BOUNDS.lo, le=THICKNESS_BOUNDS.hi,
                                allow_inf_nan=False)
    process: StoredStr = Field("", max_length=200)
    limits: dict[Quantity, LimitModel] = Field(..., min_length=1)
    source: StoredStr = Field("custom", max_length=500,
                              description="where the limits come from")

    @model_validator(mode="after")
    def _core_accepts(self) -> JointSpecModel:
        self.to_core()  # SpecError is a ValueError: a 422 naming the field
        return self

    def to_core(self) -> JointSpec:
        return JointSpec(self.name, thickness_mm=self.thickness_mm, process=self.process,
                         limits={q: Limit(v.coefficient, v.constant_mm, v.cap_mm)
                                 for q, v in self.limits.items()}, source=self.source)

    @classmethod
    def of(cls, spec: JointSpec) -> JointSpecModel:
        return cls(name=spec.name, thickness_mm=spec.thickness_mm, process=spec.process,
                   limits={q: LimitModel(coefficient=v.coefficient, constant_mm=v.constant_mm,
                                         cap_mm=v.cap_mm) for q, v in spec.limits.items()},
                   source=spec.source)


class JointSpecVersion(BaseModel):
    """A stored specification's version (``id`` names this version)."""

    id: int
    name: str
    version: int
    created: datetime
    spec: JointSpecModel
    limits_mm: dict[str, float] = Field(description="each limit at the spec's thickness")

    @classmethod
    def of(cls, row: Any) -> JointSpecVersion:
        spec = JointSpecModel.model_validate(row.spec)
        core = spec.to_core()
        return cls(id=row.id, name=row.name, version=row.version, created=row.created,
                   spec=spec, limits_mm={q: round(core.limit_mm(q) or 0.0, 6)
                                         for q in core.limits})


class InlineSpec(BaseModel):
    """A specification given with the request instead of a stored one: a ``preset``
    (ISO 5817 linear misalignment at ``level``, or the laser butt-weld window with its
    spot), or the custom limits ``gap_max_mm`` / ``step_max_mm`` / ``offset_max_mm``."""

    preset: Preset | None = Field(None, description="iso5817 or laser")
    thickness_mm: float | None = Field(None, ge=THICKNESS_BOUNDS.lo, le=THICKNESS_BOUNDS.hi,
                                       allow_inf_nan=False)
    level: Level = Field("B", description="ISO 5817 quality level")
    spot_diameter_mm: float | None = Field(None, gt=0, le=20, allow_inf_nan=False)
    gap_fraction_of_spot: float = Field(0.3, gt=0, le=1, allow_inf_nan=False)
    focal_radius_mm: float | None = Field(None, gt=0, le=20, allow_inf_nan=False)
    gap_max_mm: float | None = Field(None, gt=0, le=100, allow_inf_nan=False)
    step_max_mm: float | None = Field(None, gt=0, le=100, allow_inf_nan=False)
    offset_max_mm: float | None = Field(None, gt=0, le=100, allow_inf_nan=False)

    def given(self) -> bool:
        return self.preset is not None or any(
            v is not None for v in (self.gap_max_mm, self.step_max_mm, self.offset_max_mm))

    def inline_spec(self) -> JointSpec | None:
        """The specification these fields give, None when they give none (SpecError names
        the missing field)."""
        if not self.given():
            return None
        if self.thickness_mm is None:
            raise SpecError("thickness_mm: needed with an inline specification")
        t = self.thickness_mm
        if self.preset == "iso5817":
            return iso5817_misalignment(t, self.level)
        if self.preset == "laser":
            if self.spot_diameter_mm is None:
                raise SpecError("spot_diameter_mm: needed by the laser preset")
            return laser_butt_window(t, spot_diameter_mm=self.spot_diameter_mm,
                                     gap_fraction_of_spot=self.gap_fraction_of_spot,
                                     focal_radius_mm=self.focal_radius_mm)
        limits = {q: Limit(constant_mm=v) for q, v in (
            ("gap", self.gap_max_mm), ("step", self.step_max_mm),
            ("offset", self.offset_max_mm)) if v is not None}
        return JointSpec("inline", thickness_mm=t, limits=limits, source="custom")


class InspectionRequest(InlineSpec):
    """How a path is judged: the stored specification ``spec`` (a version's id), or an
    inline one, or else the one chosen for the path; the reference path giving the
    offset; the verdict's risk and thresholds; the operator's text for the report."""

    model_config = ConfigDict(extra="forbid")

    spec: int | None = Field(None, ge=1, le=MAX_ID, description="id of a stored "
                             "specification's version (GET /api/specs)")
    reference: int | None = Field(None, ge=1, le=MAX_ID,
                                  description="id of the reference path (offset, straightness)")
    risk: float = Field(0.05, gt=0, lt=0.5, allow_inf_nan=False,
                        description="pass only where P(exceed) ≤ risk")
    min_confidence: float = Field(0.5, ge=0, le=1, allow_inf_nan=False,
                                  description="below it a point is not measured")
    min_coverage_pct: float = Field(95.0, ge=0, le=100, allow_inf_nan=False)
    operator: StoredStr = Field("", max_length=500, description="operator's text for the "
                                "report")

    @model_validator(mode="after")
    def _one_spec(self) -> InspectionRequest:
        if self.spec is not None and self.given():
            raise ValueError("spec: give a stored specification or an inline one, not both")
        self.inline_spec()
        return self


class ReportRequest(InspectionRequest):
    """An inspection's options and the report file's format."""

    format: Literal["pdf", "html", "csv", "json"] = Field(
        "pdf", description="pdf for the audit, html for engineers (offline, with the "
        "seam's SPC charts), csv per point for MES, json")


class Stretch(BaseModel):
    quantity: Quantity
    from_mm: float = Field(description="along the seam from its first point")
    to_mm: float
    worst_mm: float
    limit_mm: float


class Stats(BaseModel):
    min_mm: float
    median_mm: float
    p95_mm: float
    max_mm: float


class Traceability(BaseModel):
    """What the report was made of and by."""

    path_id: int | None
    path_name: str
    seam: str
    taught: datetime | None
    source: str
    notes: str = Field(description="the path's notes")
    operator: str
    inspected: datetime
    seamteach_version: str
    calibration_version: str
    spec_id: int | None = Field(description="the stored version judged by; None: inline")
    spec_version: int | None


class InspectionPoints(BaseModel):
    """Per point, in seam order: arc length, position (workpiece frame, mm), verdict,
    the measured values (None: not measured), the groove's confidence, and per judged
    quantity the probability that the true value exceeds the limit."""

    s_mm: list[float]
    p_work: list[list[float]]
    state: list[Literal["pass", "fail", "not measured"]]
    confidence: list[float]
    gap_mm: list[float | None]
    step_mm: list[float | None]
    offset_mm: list[float | None]
    p_exceed: dict[str, list[float | None]]


class InspectionReport(BaseModel):
    """Is the seam weldable as fitted up? The verdict (go / no-go with its reason), the
    limits and the measurement's 1σ, coverage, the stretches out of window, statistics,
    straightness against the reference, and the points."""

    verdict: Literal["go", "no-go"]
    go: bool
    reason: str
    spec: JointSpecModel
    limits_mm: dict[str, float]
    sigma_mm: dict[str, float]
    risk: float
    min_confidence: float
    coverage_pct: float
    stretches: list[Stretch]
    stats: dict[str, Stats | None]
    unjudged: list[str]
    straightness: dict[str, float] | None = Field(
        description="against the reference: max_mm, rms_mm, rotation_deg")
    traceability: Traceability
    points: InspectionPoints
    disclaimer: str = DISCLAIMER

    @classmethod
    def of(cls, result: PathInspection, *, spec: JointSpec, risk: float,
           min_confidence: float, traceability: Traceability) -> InspectionReport:
        v = result.verdict
        by_q = {qv.quantity: qv for qv in v.quantities}

        def col(q: str) -> list[float | None]:
            qv = by_q.get(q)
            if qv is None:
                return [None] * len(v.s_mm)
            return [None if x != x else round(float(x), 5) for x in qv.value_mm]

        conf = [round(float(c), 3) for c in result.confidence]
        st = result.straightness
        return cls(
            verdict="go" if v.go else "no-go", go=v.go, reason=v.reason,
            spec=JointSpecModel.of(spec), limits_mm={q: round(by_q[q].limit_mm, 6)
                                                      for q in QUANTITIES if q in by_q},
            sigma_mm={q: by_q[q].sigma_mm for q in QUANTITIES if q in by_q}, risk=risk,
            min_confidence=min_confidence, coverage_pct=v.coverage_pct,
            stretches=[Stretch(quantity=w.quantity, from_mm=w.from_mm,
                               to_mm=w.to_mm, worst_mm=w.worst_mm, limit_mm=w.limit_mm)
                       for w in v.stretches],
            stats={q: None if s is None else Stats(min_mm=s[0], median_mm=s[1], p95_mm=s[2],
                                                   max_mm=s[3]) for q, s in v.stats.items()},
            unjudged=list(v.unjudged),
            straightness=None if st is None else {
                "max_mm": round(st.max_mm, 5), "rms_mm": round(st.rms_mm, 5),
                "rotation_deg": round(st.rotation_deg, 4)},
            traceability=traceability,
            points=InspectionPoints(
                s_mm=[round(float(x), 4) for x in v.s_mm],
                p_work=[[round(float(c), 4) for c in p] for p in result.p_work],
                state=[STATES[k] for k in v.state],
                confidence=conf, gap_mm=col("gap"), step_mm=col("step"),
                offset_mm=col("offset"),
                p_exceed={qv.quantity: [None if x != x else round(float(x), 5)
                                        for x in qv.p_exceed] for qv in v.quantities}))


class Chart(BaseModel):
    """One quantity's I-MR chart across parts (values: each part's median, mm)."""

    quantity: Quantity
    statistic: Literal["median", "max"]
    values_mm: list[float]
    moving_range_mm: list[float]
    mean_mm: float
    ucl_mm: float
    lcl_mm: float
    mr_mean_mm: float
    mr_ucl_mm: float
    out_of_control: list[bool]
    sigma_within_mm: float | None
    usl_mm: float | None
    cpk: float | None
    reason: str

    @classmethod
    def of(cls, quantity: str, statistic: str, c: ControlChart) -> Chart:
        r = round
        return cls(quantity=quantity, statistic=statistic,
                   values_mm=[r(float(x), 5) for x in c.values],
                   moving_range_mm=[r(float(x), 5) for x in c.moving_range],
                   mean_mm=r(c.mean, 6), ucl_mm=r(c.ucl, 6), lcl_mm=r(c.lcl, 6),
                   mr_mean_mm=r(c.mr_mean, 6), mr_ucl_mm=r(c.mr_ucl, 6),
                   out_of_control=[bool(x) for x in c.out_of_control],
                   sigma_within_mm=None if c.sigma_within is None else r(c.sigma_within, 6),
                   usl_mm=c.usl_mm, cpk=None if c.cpk is None else r(c.cpk, 3),
                   reason=c.reason)


class SpcPart(BaseModel):
    path_id: int
    path_name: str
    taught: datetime
    verdict: Literal["go", "no-go"]
    gap_median_mm: float | None
    step_median_mm: float | None


class SpcReport(BaseModel):
    """Parts of one seam (oldest first) and the I-MR charts of their gap and step."""

    seam: str
    spec: JointSpecModel
    parts: list[SpcPart]
    charts: list[Chart]
    parts_left_out: int = Field(0, description="older parts of the seam not charted (at "
                                "most 200 parts and 1 000 000 points in one chart)")


SpecId = Annotated[int, Field(ge=1, le=MAX_ID)]
