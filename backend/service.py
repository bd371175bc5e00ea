"""The one teaching engine of the server: at most one session at a time, shared by the
REST API and the console (thread-safe; every read is a snapshot)."""

from __future__ import annotations

import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

from backend import cameras
from backend.schemas import (
    BaslerSourceSpec,
    CameraSourceSpec,
    RecordingSourceSpec,
    SimulatedSourceSpec,
    StartTeaching,
)
from core.sim.remote import RemoteSimulatedSource, SensorProcess
from core.sim.workpieces import Workpiece, make_workpiece
from core.teach.path import PathParams, process
from core.teach.session import SessionState, TeachConfig, TeachingSession, result_document
from core.teach.sources import FrameSource, RecordingSource
from core.teach.tracking import TrackingParams
from core.teach.truth import TruePart
from core.vision.warm import warm_kernels


class Busy(RuntimeError):
    """A session is already running."""


class NotFound(LookupError):
    """The thing asked for does not exist."""


class Unavailable(RuntimeError):
    """The source cannot be opened here (no camera, no driver)."""


class OutsideDataFolder(ValueError):
    """A path in a request points outside the data folder."""


def resolve_inside(root: Path, relative: str) -> Path:
    """``root / relative`` if it stays inside ``root`` (no ``..``, no absolute path,
    no symlink out), else :class:`OutsideDataFolder`."""
    if "\x00" in relative or len(relative) > 255 or Path(relative).is_absolute():
        raise OutsideDataFolder("is outside the data folder: give a relative path inside "
                                "it (at most 255 characters, no NUL)")
    try:  # what the file system takes: 255 bytes a name (UTF-8), no lone surrogates
        too_long = any(len(part.encode("utf-8")) > 255 for part in Path(relative).parts)
    except UnicodeEncodeError:
        too_long = True
    if too_long:
        raise OutsideDataFolder("has a name the file system cannot hold (at most 255 "
                                "bytes of UTF-8 a name)")
    base = root.resolve()
    try:
        target = (base / relative).resolve()
    except (OSError, RuntimeError, ValueError):
        raise OutsideDataFolder("cannot be resolved inside the data folder") from None
    if not target.is_relative_to(base):
        raise OutsideDataFolder(f"{relative!r} is outside the data folder")
    return target


def relative_message(message: str, root: Path) -> str:
    """An error message with the data folder's absolute path left out."""
    for prefix in {str(root.resolve()), str(root.absolute()), str(root)}:
        message = message.replace(prefix + "/", "").replace(prefix, ".")
    return message


class TeachingService:
    def __init__(self, data_dir: Path, preview: Any = None,
                 calibration_file: Path | None = None, *, camera_emulation: Path | None = None,
                 gentl_producer: Path | None = None) -> None:
        self.data_dir = data_dir
        self.calibration_file = calibration_file or data_dir / "calibration.json"
        self.preview = preview  # the idle live view, paused while a session runs
        #: the recording pylon's camera emulation plays (None: the emulation is refused)
        self.camera_emulation = camera_emulation
        self.gentl_producer = gentl_producer
        self._lock = threading.Lock()
        self.session: TeachingSession | None = None
        self.generation = 0  # counts sessions (clients notice a new one)
        #: the source kind of the newest session ("simulated", "recording", "basler", …)
        self.kind: str | None = None
        #: the simulated workpiece of the newest session (None for recordings, cameras)
        self.workpiece: Workpiece | None = None
        self._spare: SensorProcess | None = None  # a simulated sensor process spawned ahead of use
        self._spare_lock = threading.Lock()
        self.warm = False  # keep a spare sensor process (warm_up)

    def warm_up(self) -> None:
        """Make the next start quick: a simulated sensor process spawned ahead of use
        (it imports while nobody waits; again after every simulated session) and the
        vision kernels of this process compiled or loaded from their cache (in a
        background thread)."""
        self.warm = True
        self._spawn_spare()
        threading.Thread(target=warm_kernels, name="seamteach-warm", daemon=True).start()

    def _spawn_spare(self) -> None:
        with self._spare_lock:
            if self._spare is None:
                self._spare = SensorProcess()

    def _take_spare(self) -> SensorProcess | None:
        with self._spare_lock:
            spare, self._spare = self._spare, None
        if spare is not None and not spare.proc.is_alive():
            spare = None
        return spare

    def close(self) -> None:
        """End the spare sensor process (the server is shutting down)."""
        with self._spare_lock:
            spare, self._spare = self._spare, None
        if spare is not None:
            spare.close()

    @property
    def true_part(self) -> TruePart | None:
        """The true shape of the newest session's part, where known (simulated)."""
        return None if self.workpiece is None else self.workpiece.true_part

    def _simulated(self, src: SimulatedSourceSpec, req: StartTeaching
                   ) -> tuple[Callable[[], FrameSource], Workpiece]:
        """An opener of the simulated sensor the session calls in its worker thread
        (building the twin takes a second: the start does not wait), and its part."""
        workpiece = make_workpiece(src.workpiece, seed=src.seed)
        spare = self._take_spare()

        def open_sensor() -> FrameSource:
            # rendered in its own process, as a camera delivers frames: the rendering
            # does not compete with the server for this interpreter
            return RemoteSimulatedSource(workpiece, process=spare, fps=req.fps,
                                         speed_mm_min=req.speed_mm_min, seed=src.seed,
                                         realtime=src.realtime)

        return open_sensor, workpiece

    def _basler(self, src: BaslerSourceSpec, req: StartTeaching) -> Callable[[], FrameSource]:
        """An opener of a Basler camera the session calls in its worker thread, once the
        idle preview has released the camera; what can be checked at once is checked
        here (the answer names it)."""
        try:
            cameras.check(src, emulation=self.camera_emulation,
                          calibration_file=self.calibration_file)
        except cameras.CameraUnavailable as exc:
            raise Unavailable(str(exc)) from None

        def open_camera() -> FrameSource:
            if self.preview is not None:
                self.preview.stop(timeout=5.0)  # the preview's worker closes the camera
            return cameras.open_camera(src, fps=req.fps, speed_mm_min=req.speed_mm_min,
                                       emulation=self.camera_emulation,
                                       calibration_file=self.calibration_file)

        return open_camera

    def select_camera(self, spec: BaslerSourceSpec | None, fps: float) -> None:
        """The camera the idle preview shows, with its exposures and gain (None: the
        simulated twin); refused while a session runs (its camera is in use)."""
        session = self.session
        if session is not None and not session.snapshot().finished:
            raise Busy("a teaching session is running: camera settings change while idle")
        if self.preview is None:
            raise Unavailable("this server has no idle preview")
        self.preview.select(spec, lambda s: self.camera_preview(s, fps))

    @property
    def selected_camera(self) -> BaslerSourceSpec | None:
        return getattr(self.preview, "selected", None)

    def camera_preview(self, spec: BaslerSourceSpec, fps: float) -> Any:
        """The idle live picture of ``spec``'s camera (checked at once)."""
        from core.camera.preview import CameraPreview

        try:
            info = cameras.check(spec, emulation=self.camera_emulation,
                                 calibration_file=self.calibration_file)
        except cameras.CameraUnavailable as exc:
            raise Unavailable(str(exc)) from None
        return CameraPreview(lambda: cameras.open_camera(
            spec, fps=fps, speed_mm_min=0.0, emulation=self.camera_emulation,
            calibration_file=self.calibration_file, loop=True), f"{info.model} ({info.serial})")

    def _source(self, req: StartTeaching) -> FrameSource:
        """A recording or camera source, opened here."""
        src = req.source
        if isinstance(src, RecordingSourceSpec):
            folder = resolve_inside(self.data_dir, src.path)
            if not (folder / "recording.json").is_file():
                raise NotFound(f"no recording at {src.path!r}")
            return RecordingSource(folder)
        if isinstance(src, CameraSourceSpec):
            from core.camera.harvesters import HarvestersGrabber
            from core.camera.source import CameraSource
            from core.formats.calibfile import load_calibration

            if self.gentl_producer is None:
                raise Unavailable("a GenICam camera needs the server's GenTL producer: set "
                                  "SEAMTEACH_GENTL_PRODUCER to its .cti file")
            cal_path = self.calibration_file
            if not cal_path.is_file():
                raise Unavailable("a camera needs the sensor's calibration.json in the data "
                                  "folder (PUT /api/calibration)")
            try:
                grabber = HarvestersGrabber(str(self.gentl_producer), src.device)
            except Exception as exc:  # no harvesters, no producer, no camera
                raise Unavailable(f"camera: {exc}") from None
            return CameraSource(grabber, load_calibration(cal_path), fps=req.fps,
                                speed_mm_min=req.speed_mm_min)
        raise ValueError(f"unknown source kind {src.kind!r}")

    def start(self, req: StartTeaching) -> SessionState:
        """Start a session (the one start model of REST, console and CLI)."""
        with self._lock:
            if self.session is not None and self.session.alive:
                if not self.session.snapshot().finished:
                    raise Busy("a teaching session is already running; stop it first")
                self.session.join(5.0)  # it has ended and is releasing its thread
            config = TeachConfig(tracking=TrackingParams(kp=req.kp, ki=req.ki),
                                 path=PathParams(spacing_mm=req.spacing_mm))
            if isinstance(req.source, SimulatedSourceSpec):
                opener, workpiece = self._simulated(req.source, req)
                session = TeachingSession(config=config, opener=opener,
                                          name=f"simulated {workpiece.name}")
            elif isinstance(req.source, BaslerSourceSpec):
                session = TeachingSession(config=config, opener=self._basler(req.source, req),
                                          name="Basler camera")
                workpiece = None
            else:
                session, workpiece = TeachingSession(self._source(req), config), None
            if self.preview is not None:  # the answer never waits for the preview
                self.preview.stop(timeout=0.0)
            self.workpiece = workpiece
            self.kind = req.source.kind
            session.on_end = self._session_ended
            self.session = session
            self.generation += 1
            session.start()
            return session.snapshot()

    def _session_ended(self) -> None:
        if self.preview is not None:
            self.preview.start()
        if self._spare is None and self.workpiece is not None and self.warm:
            try:  # the next simulated session's sensor, spawned while nobody waits
                self._spawn_spare()
            except Exception:  # a start without a spare is only slower
                pass

    def stop(self, timeout: float = 2.0) -> SessionState:
        session = self.session
        if session is None:
            raise NotFound("no teaching session")
        session.stop(timeout)
        return session.snapshot()

    def snapshot(self) -> SessionState | None:
        session = self.session
        return session.snapshot() if session is not None else None

    def current_document(self) -> dict[str, Any]:
        """The path so far (processed from the raw points) as a path document."""
        session = self.session
        if session is None:
            raise NotFound("no teaching session")
        st = session.snapshot()
        if session.calibration is None:
            raise NotFound("no path yet: the session is still opening its source")
        if st.path is None:
            from dataclasses import replace

            st = replace(st, path=process(st.raw_points, session.config.path))
        return result_document(session, st)

    def shutdown(self) -> None:
        session = self.session
        if session is not None:
            session.stop(2.0)
        self.close()
