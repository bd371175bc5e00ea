"""The one teaching engine of the server: at most one session at a time, shared by the
REST API and the console (thread-safe; every read is a snapshot). Its sources come from
``backend.services.teaching.sources``, the spare sensor process from
``backend.services.teaching.spare``."""

from __future__ import annotations

import threading
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from backend.errors import Busy, NotFound, NotReady, Unavailable
from backend.schemas import BaslerSourceSpec, SimulatedSourceSpec, StartTeaching
from backend.services.stage import StageLink
from backend.services.teaching.sources import (
    SourcePlace,
    camera_preview,
    open_source,
    sensor_args,
    teach_params,
)
from backend.services.teaching.spare import SpareSensor
from core.formats.pathfile import Detection
from core.sim.kernels import KernelPreparation
from core.sim.workpieces import Workpiece
from core.teach.path import process
from core.teach.session import SessionState, TeachingSession, result_document
from core.teach.truth import TruePart

#: how long after a simulated session's start the next one's sensor process is spawned (s):
#: its imports and twin take about 3 s of one core, after the session's own sensor starts
SPARE_DELAY_S = 1.0


def _in_spare(req: StartTeaching) -> bool:
    """Is ``req``'s source rendered by a spare sensor process (the twin on its own stage)?"""
    return isinstance(req.source, SimulatedSourceSpec) and req.source.stage == "twin"


class TeachingService:
    def __init__(self, data_dir: Path, preview: Any = None,
                 calibration_file: Path | None = None, *, camera_emulation: Path | None = None,
                 gentl_producer: Path | None = None, stage: StageLink | None = None) -> None:
        self.data_dir = data_dir
        self.place = SourcePlace(data_dir=data_dir,
                                 calibration_file=calibration_file or data_dir / "calibration.json",
                                 camera_emulation=camera_emulation, gentl_producer=gentl_producer,
                                 stage=stage)
        self.preview = preview  # the idle live view, paused while a session runs
        self._lock = threading.Lock()
        self.session: TeachingSession | None = None
        self.generation = 0  # counts sessions (clients notice a new one)
        #: the source kind of the newest session ("simulated", "recording", "basler", …)
        self.kind: str | None = None
        #: the simulated workpiece of the newest session (None for recordings, cameras)
        self.workpiece: Workpiece | None = None
        self.spare = SpareSensor()
        #: the vision kernels compiled (in a process of their own) and loaded before the
        #: first session: started by :meth:`warm_up`; until it ends, a start is refused
        self.kernels = KernelPreparation()

    def warm_up(self, expected: StartTeaching | None = None) -> None:
        """Make the next start quick: a simulated sensor process spawned ahead of use
        (again during every simulated session, for the next one), the twin of
        ``expected`` built in it, and the vision kernels compiled into their cache in a
        process of their own, then loaded here (:attr:`kernels`: its progress)."""
        self.kernels.start()
        if expected is not None:
            self.prepare(expected)
        self.spare.keep()

    def prepare(self, req: StartTeaching) -> bool:
        """The start the operator has set up (not started): a simulated twin is built
        ahead in the spare sensor process, so that the start with these settings is quick.
        False when there is nothing to prepare (another source, no spare kept)."""
        if not _in_spare(req):
            return False
        workpiece, kwargs = sensor_args(req)
        self.spare.expect(workpiece, **kwargs)
        return self.spare.kept

    @property
    def true_part(self) -> TruePart | None:
        """The true shape of the newest session's part, where known (simulated)."""
        return None if self.workpiece is None else self.workpiece.true_part

    def select_camera(self, spec: BaslerSourceSpec | None, fps: float) -> None:
        """The camera the idle preview shows, with its exposures and gain (None: the
        simulated twin); refused while a session runs (its camera is in use)."""
        session = self.session
        if session is not None and not session.snapshot().finished:
            raise Busy("a teaching session is running: camera settings change while idle")
        if self.preview is None:
            raise Unavailable("this server has no idle preview")
        self.preview.select(spec, lambda s: camera_preview(s, fps, self.place))

    @property
    def selected_camera(self) -> BaslerSourceSpec | None:
        return getattr(self.preview, "selected", None)

    def _release_camera(self) -> None:
        if self.preview is not None:
            self.preview.stop(timeout=5.0)  # the preview's worker closes the camera

    def start(self, req: StartTeaching) -> SessionState:
        """Start a session (the one start model of REST, console and CLI); refused
        (:class:`NotReady`) while the vision kernels are being prepared."""
        if self.kernels.preparing:
            raise NotReady(f"{self.kernels.progress.text}: a session can start once they "
                           "are ready (a minute on a first run, then never again)")
        with self._lock:
            if self.session is not None and self.session.alive:
                if not self.session.snapshot().finished:
                    raise Busy("a teaching session is already running; stop it first")
                self.session.join(5.0)  # it has ended and is releasing its thread
            spare = None
            if _in_spare(req):
                spare = self.spare.take()
                workpiece, kwargs = sensor_args(req)
                self.spare.expect(workpiece, **kwargs)  # the next spare builds this twin
            opening = open_source(req, self.place, spare=spare,
                                  release_camera=self._release_camera)
            session = opening.session(teach_params(req))
            if self.preview is not None:  # the answer never waits for the preview
                self.preview.stop(timeout=0.0)
            self.workpiece = opening.workpiece
            self.kind = req.source.kind
            session.on_end = self._session_ended
            self.session = session
            self.generation += 1
            session.start()
            if spare is not None or _in_spare(req):
                # the next simulated session's sensor: spawned while this one runs (once
                # its own has started), ready before the operator starts again
                self.spare.refill(delay_s=SPARE_DELAY_S)
            return session.snapshot()

    def running(self) -> bool:
        """Is a teaching session running (not yet finished)?"""
        with self._lock:
            return self.session is not None and self.session.alive and \
                not self.session.snapshot().finished

    def _session_ended(self) -> None:
        if self.preview is not None:
            self.preview.start()
        if self.workpiece is not None:
            self.spare.refill()  # the next simulated session's sensor, while nobody waits

    def stop(self, timeout: float = 2.0) -> SessionState:
        session = self.session
        if session is None:
            raise NotFound("no teaching session")
        session.stop(timeout)
        return session.snapshot()

    def snapshot(self) -> SessionState | None:
        session = self.session
        return session.snapshot() if session is not None else None

    def current_document(self, *, detections: bool = True) -> dict[str, Any]:
        """The path so far (processed from the raw points) as a path document; without
        ``detections`` their entry is empty (see :meth:`current_streamed`)."""
        return self._document(self._current(), detections=detections)

    def current_streamed(self) -> tuple[dict[str, Any], Iterable[Detection]]:
        """The path so far as a path document with its ``detections`` entry empty, and
        those detections read from the same session's log one at a time (for a writer
        that streams them: :func:`core.formats.pathfile.document_text`)."""
        session = self._current()
        return self._document(session, detections=False), session.detections

    def _current(self) -> TeachingSession:
        session = self.session
        if session is None:
            raise NotFound("no teaching session")
        return session

    @staticmethod
    def _document(session: TeachingSession, *, detections: bool) -> dict[str, Any]:
        st = session.snapshot()
        if session.calibration is None:
            raise NotFound("no path yet: the session is still opening its source")
        if st.path is None:
            from dataclasses import replace

            st = replace(st, path=process(st.raw_points, session.config.path))
        doc = result_document(session, st, detections=detections)
        # a session a fault ended (the stage, the camera): the path up to it, marked
        doc["statistics"]["partial"] = st.state == "error"
        return doc

    def shutdown(self) -> None:
        session = self.session
        if session is not None:
            session.stop(2.0)
        self.spare.close()
