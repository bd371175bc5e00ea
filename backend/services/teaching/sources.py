"""A start request turned into a teaching session's source: the one way REST, the console
and the CLI open the simulated twin, a recording, a Basler camera or a GenICam camera."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from backend.errors import Conflict, NotFound, Unavailable
from backend.runtime import cameras
from backend.runtime.cameras import CameraInfo
from backend.runtime.datafolder import resolve_inside
from backend.schemas import (
    BaslerSourceSpec,
    CameraSourceSpec,
    RecordingSourceSpec,
    SimulatedSourceSpec,
    StartTeaching,
)
from backend.services.stage import NOT_CONFIGURED, StageLink
from core.sim.remote import RemoteSimulatedSource, SensorProcess
from core.sim.workpieces import Workpiece, make_workpiece
from core.teach.path import PathParams
from core.teach.session import TeachingSession, TeachParams
from core.teach.sources import FrameSource, RecordingSource
from core.teach.tracking import TrackingParams


@dataclass(frozen=True, kw_only=True)
class SourcePlace:
    """Where this server's sources are: the data folder (recordings are confined to it),
    the sensor's calibration file, pylon's emulation recording, the GenTL producer and the
    link to the cell's PLC (None: refused)."""

    data_dir: Path
    calibration_file: Path
    camera_emulation: Path | None = None
    gentl_producer: Path | None = None
    stage: StageLink | None = None


@dataclass(frozen=True, kw_only=True)
class Opening:
    """A source ready to teach from: opened (``source``) or opened by the session's worker
    thread (``opener``: a slow source never holds up the start); ``workpiece`` is the
    simulated part (None for recordings and cameras)."""

    source: FrameSource | None = None
    opener: Callable[[], FrameSource] | None = None
    name: str = ""
    workpiece: Workpiece | None = None

    def session(self, config: TeachParams, recorder: Any = None) -> TeachingSession:
        if self.source is not None:
            return TeachingSession(self.source, config, recorder)
        return TeachingSession(config=config, recorder=recorder, opener=self.opener,
                               name=self.name)

    def opened(self) -> FrameSource:
        """The source itself, opened here (the CLI, which waits for it anyway)."""
        if self.source is not None:
            return self.source
        assert self.opener is not None
        return self.opener()


def teach_params(req: StartTeaching) -> TeachParams:
    """The engine's configuration from the start request."""
    return TeachParams(tracking=TrackingParams(kp=req.kp, ki=req.ki),
                       path=PathParams(spacing_mm=req.spacing_mm))


def _camera_checked(spec: BaslerSourceSpec, place: SourcePlace) -> CameraInfo:
    try:
        return cameras.check(spec, emulation=place.camera_emulation,
                             calibration_file=place.calibration_file)
    except cameras.CameraUnavailable as exc:
        raise Unavailable(str(exc)) from None


def sensor_args(req: StartTeaching) -> tuple[Workpiece, dict[str, Any]]:
    """The simulated sensor a request asks for: its workpiece and the
    :class:`core.sim.source.SimulatedSource` arguments."""
    src = req.source
    assert isinstance(src, SimulatedSourceSpec)
    return (make_workpiece(src.workpiece, seed=src.seed),
            {"fps": req.fps, "speed_mm_min": req.speed_mm_min, "seed": src.seed})


def open_source(req: StartTeaching, place: SourcePlace, *, spare: SensorProcess | None = None,
                release_camera: Callable[[], None] | None = None) -> Opening:
    """The source ``req`` names. What can be checked at once is checked here (the answer
    names it: :class:`NotFound`, :class:`Unavailable`, ``OutsideDataFolder``).

    ``spare``: a simulated sensor process spawned ahead of use (else one is spawned);
    ``release_camera``: called in the worker thread before a Basler camera opens (the
    idle preview lets go of it)."""
    src = req.source
    if isinstance(src, SimulatedSourceSpec) and src.stage == "opcua":
        return _over_plc(req, place)
    if isinstance(src, SimulatedSourceSpec):
        workpiece, kwargs = sensor_args(req)

        def open_sensor() -> FrameSource:
            # rendered in its own process, as a camera delivers frames: the rendering does
            # not compete with the engine for this interpreter
            return RemoteSimulatedSource(workpiece, process=spare, realtime=src.realtime,
                                         **kwargs)

        return Opening(opener=open_sensor, name=f"simulated {workpiece.name}",
                       workpiece=workpiece)
    if isinstance(src, BaslerSourceSpec):
        _camera_checked(src, place)

        def open_camera() -> FrameSource:
            if release_camera is not None:
                release_camera()
            return cameras.open_camera(src, fps=req.fps, speed_mm_min=req.speed_mm_min,
                                       emulation=place.camera_emulation,
                                       calibration_file=place.calibration_file)

        return Opening(opener=open_camera, name="Basler camera")
    if isinstance(src, RecordingSourceSpec):
        folder = resolve_inside(place.data_dir, src.path)
        if not (folder / "recording.json").is_file():
            raise NotFound(f"no recording at {src.path!r}")
        return Opening(source=RecordingSource(folder))
    if isinstance(src, CameraSourceSpec):
        return Opening(source=_genicam(src, req, place))
    raise ValueError(f"unknown source kind {src.kind!r}")


def _over_plc(req: StartTeaching, place: SourcePlace) -> Opening:
    """The twin's camera on the stage the PLC moves: connected here (what is wrong with the
    link is the answer: :class:`Conflict` naming the endpoint, node or setting), driven to
    the start and run by the session's worker."""
    from core.sim.plc_source import PlcTwinSource

    if place.stage is None:
        raise Conflict(NOT_CONFIGURED)
    workpiece, kwargs = sensor_args(req)
    stage = place.stage.connect()

    def open_over_plc() -> FrameSource:
        return PlcTwinSource(workpiece, stage, **kwargs)

    return Opening(opener=open_over_plc, name=f"simulated {workpiece.name} over OPC UA",
                   workpiece=workpiece)


def _genicam(src: CameraSourceSpec, req: StartTeaching, place: SourcePlace) -> FrameSource:
    from core.camera.harvesters import HarvestersGrabber
    from core.camera.source import CameraSource
    from core.formats.calibfile import load_calibration

    if place.gentl_producer is None:
        raise Unavailable("a GenICam camera needs the server's GenTL producer: set "
                          "SEAMTEACH_GENTL_PRODUCER to its .cti file")
    if not place.calibration_file.is_file():
        raise Unavailable(cameras.CALIBRATION_MISSING)
    try:
        grabber = HarvestersGrabber(str(place.gentl_producer), src.device)
    except Exception as exc:  # no harvesters, no producer, no camera
        raise Unavailable(f"camera: {exc}") from None
    return CameraSource(grabber, load_calibration(place.calibration_file), fps=req.fps,
                        speed_mm_min=req.speed_mm_min)


def camera_preview(spec: BaslerSourceSpec, fps: float, place: SourcePlace) -> Any:
    """The idle live picture of ``spec``'s camera (checked at once)."""
    from core.camera.preview import CameraPreview

    info = _camera_checked(spec, place)
    return CameraPreview(lambda: cameras.open_camera(
        spec, fps=fps, speed_mm_min=0.0, emulation=place.camera_emulation,
        calibration_file=place.calibration_file, loop=True), f"{info.model} ({info.serial})")
