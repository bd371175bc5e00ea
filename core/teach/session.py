"""The teaching session: one worker thread that reads frames from a source, detects the
groove (LED frames) and the stripes (laser frames), steers the stage to keep the seam
centred, fuses each LED frame with the laser frames around it and assembles the path.

States: ``idle`` → ``running`` → ``finishing`` → ``done``, or ``error`` with the reason.
:meth:`TeachingSession.snapshot` returns the latest immutable :class:`SessionState`; the
worker replaces it after every frame, so readers never block the worker and a slow
reader simply sees a newer state next time (no backlog).
"""

from __future__ import annotations

import threading
import time
import traceback
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from core.bounds import bounded, check_bounds, param
from core.formats.calibfile import Calibration
from core.formats.pathfile import Detection, ProcessedPath, RawPoints
from core.geometry.stage import stage_xyz
from core.teach.path import PathParams, process
from core.teach.sources import Frame, FrameSource, SourceFailed
from core.teach.spool import DetectionLog, RawChunks, RawLog, concat_chunks
from core.teach.tracking import PIController, TrackingParams, seam_offset
from core.vision.fusion import FusionParams, fuse, laser_near, to_workpiece
from core.vision.groove import GrooveDetection, GrooveParams, detect_groove
from core.vision.laser import (
    LaserPoints,
    StripeParams,
    StripeSet,
    extract_stripes,
    triangulate,
)

STATES = ("idle", "starting", "running", "finishing", "done", "error")


@dataclass(frozen=True)
class TeachParams:
    """Settings of a teaching session: the detectors', the fusion's, the tracker's and
    the path's parameter sets, and the session's own. Each field: default, unit, range
    and what it does, in its declaration (``docs/parameters.md`` lists them all)."""

    groove: GrooveParams = param(default_factory=GrooveParams, doc="the groove detector "
                                 "(LED frames)")
    stripes: StripeParams = param(default_factory=StripeParams, doc="the stripe extractor "
                                  "(laser frames)")
    fusion: FusionParams = param(default_factory=FusionParams, doc="the seam pixel's ray "
                                 "with the plates' fits")
    tracking: TrackingParams = param(default_factory=TrackingParams, doc="the PI tracker")
    path: PathParams = param(default_factory=PathParams, doc="raw points to the taught path")
    pair_window_frames: float = bounded(3.5, 0.5, 30.0, unit="frames", doc="laser frames "
                                        "within this many frame periods of an LED frame "
                                        "are fused with it")
    publish: Literal["causal", "window"] = param(
        "causal", doc="causal: an LED frame's seam point is published as the frame "
        "arrives, fused with the laser frames already received (moved by the stage's "
        "displacement), and replaced by the point fused with the whole window when it "
        "closes; window: published only when the window closes")
    lost_distance_mm: float = bounded(6.0, 0.0, 1000.0, lo_open=True, unit="mm",
                                      doc="the session finishes when the groove has been "
                                      "lost over this much travel")
    search_distance_mm: float = bounded(25.0, 0.0, 10000.0, unit="mm", doc="before the "
                                        "groove is first found (a seam that starts inside "
                                        "the teaching range) the search goes on over this "
                                        "much travel")
    history: int = bounded(300, 1, 100000, doc="points of the tracking-error history kept "
                           "for the display")
    source_timeout_s: float = bounded(3.0, 0.0, 600.0, lo_open=True, unit="s", doc="the "
                                      "session fails when the source has delivered no image "
                                      "for this long")

    def __post_init__(self) -> None:
        check_bounds(self)


@dataclass(frozen=True)
class SessionState:
    """What the console and the API show. Arrays are never modified after publication.

    ``raw``: the fused points so far as chunks (one per fused LED frame, workpiece frame;
    a :class:`core.teach.spool.RawChunks`, the older ones on disk), so a viewer can send
    only the new ones; ``path``: the processed path once done;
    ``laser_work``: the latest laser frame's points (workpiece frame, N×3 mm);
    ``laser_recent``: (frame index, points) of the last few laser frames, newest last, so
    a viewer that reads less often than frames arrive still sees every frame;
    ``tracking``: (t s, error mm) pairs, newest last; ``timings_ms``: moving averages per
    stage; ``fps``: frames processed per second of wall time.
    """

    state: str = "idle"
    reason: str = ""
    source: str = ""
    frames: int = 0
    led_frames: int = 0
    laser_frames: int = 0
    dropped: int = 0
    last_problem: str = ""
    fps: float = 0.0
    timings_ms: dict[str, float] = field(default_factory=dict)
    led_image: np.ndarray | None = None
    laser_image: np.ndarray | None = None
    groove: GrooveDetection | None = None
    stripes: StripeSet | None = None
    laser_work: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)))
    laser_recent: tuple[tuple[int, NDArray[np.float64]], ...] = ()
    tracking_error_mm: float = float("nan")
    tracking: tuple[tuple[float, float], ...] = ()
    raw: Sequence[RawPoints] = ()
    path: ProcessedPath | None = None
    stage: NDArray[np.float64] = field(default_factory=lambda: np.zeros(2))

    @property
    def raw_points(self) -> RawPoints:
        return concat_chunks(self.raw)

    @property
    def finished(self) -> bool:
        return self.state in ("done", "error")

    @property
    def raw_count(self) -> int:
        """Fused points so far."""
        if isinstance(self.raw, RawChunks):
            return self.raw.points
        return sum(len(c) for c in self.raw)

    @property
    def path_points(self) -> int:
        return len(self.path) if self.path is not None else 0

    @property
    def path_length_mm(self) -> float:
        return self.path.length_mm if self.path is not None else 0.0


class SourceStalled(SourceFailed):
    """The frame source stopped delivering images."""


@dataclass
class _PendingLed:
    frame: Frame
    groove: GrooveDetection
    #: where its causal point stands in the raw list (None: not published yet)
    slot: int | None = None
    #: how many laser frames its published point was fused with
    fused_with: int = 0


class TeachingSession:
    """One teaching run over a frame source (see the module): :meth:`start` it (or
    :meth:`run` it to the end), read :meth:`snapshot` at any rate, :meth:`stop` it.

    Parameters
    ----------
    source : FrameSource, optional
        The frames (LED and laser, each with its stage position, mm) and the calibration
        they are measured with; or
    opener : callable, optional
        … a function that opens the source, called by the worker thread (state
        "starting" until then, so that starting never waits for a slow source).
    config : TeachParams, optional
        The detectors', fusion's, tracker's and path's settings.
    recorder : RecordingWriter-like, optional
        Entered on start, its ``add_frame`` given every frame as it arrives.
    name : str
        The source's name shown before an ``opener`` has opened it.

    The published :class:`SessionState` carries the fused points (workpiece frame, mm),
    the tracking error (mm) and, once done, the processed path."""

    def __init__(self, source: FrameSource | None = None, config: TeachParams | None = None,
                 recorder: Any = None, *, opener: Callable[[], FrameSource] | None = None,
                 name: str = "") -> None:
        if (source is None) == (opener is None):
            raise ValueError("give either a source or an opener")
        #: the frame source; with an ``opener`` it is opened by the worker thread (state
        #: "starting" until then), so that starting never waits for a slow source
        self.source: FrameSource = source  # type: ignore[assignment]
        self._opener = opener
        self.config = config or TeachParams()
        self.calibration = source.calibration if source is not None else None
        self.recorder = recorder
        self.detections = DetectionLog()  # (on disk: a long run holds no curve per frame)
        self._state = SessionState(source=source.name if source is not None else name)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        #: called by the worker thread once the session has ended (done or error)
        self.on_end: Any = None

    # -- control -------------------------------------------------------------------
    def start(self) -> None:
        if self._thread is not None:
            raise RuntimeError("a session runs once; create a new one")
        self._publish(state="running" if self._opener is None else "starting")
        self._thread = threading.Thread(target=self._run, name="seamteach-teach", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 1.0) -> bool:
        """Ask the worker to finish (the path so far is kept) and wait up to ``timeout``
        seconds; True when the thread has ended."""
        self._stop.set()
        return self.join(timeout)

    def join(self, timeout: float | None = None) -> bool:
        if self._thread is None:
            return True
        self._thread.join(timeout)
        return not self._thread.is_alive()

    def run(self) -> SessionState:
        """Start, wait for the end, and return the final state."""
        self.start()
        self.join()
        return self.snapshot()

    def snapshot(self) -> SessionState:
        """The newest published state (immutable; never blocks the worker)."""
        with self._lock:
            return self._state

    @property
    def alive(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    # -- the worker ----------------------------------------------------------------
    def _publish(self, **changes: Any) -> None:
        with self._lock:
            self._state = replace(self._state, **changes)

    def _open(self) -> bool:
        """Open the source of a session started with an opener; False when a stop came
        first (the source is then closed again)."""
        if self._opener is None:
            return True
        source = self._opener()
        self.source, self.calibration = source, source.calibration
        if self._stop.is_set():
            source.close()
            return False
        self._publish(state="running", source=source.name)
        return True

    def _run(self) -> None:
        try:
            opened = self._open()
        except Exception as exc:  # the source could not be opened: reported
            self._publish(state="error", reason=f"the source could not be opened: "
                          f"{type(exc).__name__}: {exc}")
            if self.on_end is not None:
                self.on_end()
            return
        if not opened:
            self._publish(state="done", reason="stopped before the source opened")
            if self.on_end is not None:
                self.on_end()
            return
        w = _Worker(self)
        final: dict[str, Any] = {}
        try:
            if self.recorder is not None:
                self.recorder.__enter__()
            try:
                reason, state = w.loop(), "done"
            except SourceFailed as exc:  # an error, but the path so far is kept
                reason, state = str(exc), "error"
            self._publish(state="finishing", reason=reason)
            w.finish()
            final = {"state": state, "path": w.path, "reason": reason}
        except Exception as exc:  # reported, never lost: the thread ends here
            where = f" (frame {w.current})" if w.current is not None else ""
            tb = traceback.extract_tb(exc.__traceback__)[-1]
            final = {"state": "error", "reason": f"{type(exc).__name__}: {exc}{where} at "
                     f"{tb.filename.rsplit('/', 1)[-1]}:{tb.lineno}"}
        finally:
            try:
                if self.source.closed_loop:
                    self.source.command_velocity(0.0, 0.0)
            finally:
                self.source.close()
                if self.recorder is not None and getattr(self.recorder, "count", 1) > 0:
                    self.recorder.__exit__(None, None, None)
                # the end is published once everything is released: whoever sees
                # done/error can start the next session
                self._publish(**final, **w.counters())
                if self.on_end is not None:
                    self.on_end()


class _Worker:
    """The state of one run, owned by the worker thread."""

    def __init__(self, session: TeachingSession) -> None:
        self.s = session
        self.cfg = session.config
        if session.calibration is None:
            raise RuntimeError("the source has no calibration")
        self.cal: Calibration = session.calibration
        self.pid = PIController(self.cfg.tracking)
        self.window = self.cfg.pair_window_frames / session.source.fps
        self.pending: deque[_PendingLed] = deque()
        self.lasers: deque[tuple[float, NDArray, LaserPoints]] = deque()
        self.raw = RawLog()  # (on disk once final: a long run holds no points in memory)
        self.path: ProcessedPath | None = None
        self.current: int | None = None
        self.last_index = -1
        self.frames = self.led = self.laser = self.dropped = 0
        self.problem = ""
        self.timings: dict[str, float] = {}
        self.history: deque[tuple[float, float]] = deque(maxlen=self.cfg.history)
        self.laser_recent: deque[tuple[int, NDArray]] = deque(maxlen=8)
        self.found_once = False
        self.lost_since: float | None = None  # stage y where the groove was lost
        self.end_seen = False  # the last groove found showed the seam's end
        # the local surface (workpiece frame) for the tracking error; before the first
        # fused point: the plane the camera's optical axis meets at its working distance
        T = self.cal.T_world_camera
        self.surface_work = (T[:3, 3] + T[:3, 2] * (-T[2, 3] / T[2, 2]) if abs(T[2, 2]) > 0.1
                             else T[:3, 3] + 30.0 * T[:3, 2], -T[:3, 2].copy())
        self.surface_known = False
        self.surface_frame = -1  # the LED frame the surface was last taken from
        self.t_start = time.monotonic()
        self.fps = 0.0

    def counters(self) -> dict[str, Any]:
        return {"frames": self.frames, "led_frames": self.led, "laser_frames": self.laser,
                "dropped": self.dropped, "last_problem": self.problem,
                "timings_ms": dict(self.timings), "raw": self.raw.view(), "fps": self.fps}

    def _time(self, name: str, t0: float) -> None:
        ms = 1e3 * (time.perf_counter() - t0)
        old = self.timings.get(name)
        self.timings[name] = ms if old is None else 0.9 * old + 0.1 * ms

    def loop(self) -> str:
        src = self.s.source
        last_image = time.monotonic()
        while True:
            if self.s._stop.is_set():
                return "stopped"
            frame = src.read()
            if frame is None:
                return "end of the source"
            self.current = frame.index
            now = time.monotonic()
            if frame.image is not None:
                last_image = now
            elif now - last_image > self.cfg.source_timeout_s:
                raise SourceStalled(f"the source delivered no image for "
                                    f"{now - last_image:.1f} s (last: {frame.error})")
            if self.s.recorder is not None and frame.image is not None:
                self.s.recorder.add_frame(frame.image, frame.light, frame.t, frame.stage)
            reason = self.step(frame)
            if reason:
                return reason
            if src.closed_loop and src.at_limit():
                return "the stage reached its travel limit"

    def _drop(self, why: str) -> None:
        self.dropped += 1
        self.problem = why

    def step(self, frame: Frame) -> str:
        """Process one frame; a reason to finish, or ''."""
        t0 = time.perf_counter()
        self.frames += 1
        elapsed = time.monotonic() - self.t_start
        self.fps = self.frames / elapsed if elapsed > 0 else 0.0
        if frame.lost:
            self.dropped += frame.lost
            self.problem = (f"{frame.lost} frame(s) lost before frame {frame.index} (the "
                            "camera's frame counter jumped)")
        if frame.image is None:
            self._drop(f"frame {frame.index}: {frame.error or 'no image'}")
            self.s._publish(**self.counters())
            return ""
        if frame.index <= self.last_index:
            self._drop(f"frame {frame.index} arrived after frame {self.last_index}: skipped")
            self.s._publish(**self.counters())
            return ""
        self.last_index = frame.index
        finish = ""
        if frame.light == "led":
            finish = self._led(frame, frame.image)
        elif frame.light == "laser":
            self._laser(frame, frame.image)
        else:
            self._drop(f"frame {frame.index}: unknown light {frame.light!r}")
        self._fuse_ready(frame.t)
        self._time("frame", t0)
        self.s._publish(stage=np.asarray(frame.stage, float)[:2].copy(), **self.counters())
        return finish

    def _led(self, frame: Frame, image: np.ndarray) -> str:
        t0 = time.perf_counter()
        g = detect_groove(image, self.cfg.groove)
        self._time("groove", t0)
        self.led += 1
        self.s.detections.append(Detection(frame.index, g.valid, g.pixels if g.valid
                                           else np.zeros((0, 2))))
        t0 = time.perf_counter()
        p_cam, n_cam = self._surface_in_camera(frame.stage)
        src = self.s.source
        vy = src.vy  # mm/s, the stage's travel speed
        # the command acts from the next frame until the next LED frame: ~2 periods on
        lead = -vy * 2.0 / src.fps
        off = seam_offset(g, self.cal, p_cam, n_cam, lead_mm=lead)
        if src.closed_loop:
            ff = off.slope * vy * 60.0 if np.isfinite(off.slope) else 0.0  # mm/min
            src.command_velocity(self.pid.update(off.error_mm, ff) / 60.0, None)
        self._time("tracking", t0)
        if np.isfinite(off.error_mm):
            self.history.append((frame.t, off.error_mm))
        y = float(frame.stage[1])
        if g.valid and np.isfinite(off.error_mm):
            self.found_once, self.lost_since = True, None
            self.end_seen = any(g.ends)  # the seam ends in view (a plate's edge)
        elif self.lost_since is None:
            self.lost_since = y
        self.s._publish(led_image=image, groove=g, tracking_error_mm=off.error_mm,
                        tracking=tuple(self.history))
        if g.valid:
            item = _PendingLed(frame, g)
            self.pending.append(item)
            if self.cfg.publish == "causal":
                self._publish_early(item)
        limit = self.cfg.lost_distance_mm if self.found_once else self.cfg.search_distance_mm
        if self.lost_since is not None and abs(y - self.lost_since) > limit:
            if not self.found_once:
                return f"no groove found within {limit:g} mm"
            if self.end_seen:
                return "the seam ended in view (a plate's edge)"
            return f"the groove was lost for {limit:g} mm"
        return ""

    def _laser(self, frame: Frame, image: np.ndarray) -> None:
        t0 = time.perf_counter()
        stripes = extract_stripes(image, self.cal, self.cfg.stripes)
        pts = triangulate(stripes, self.cal)
        self._time("laser", t0)
        self.laser += 1
        self.lasers.append((frame.t, np.asarray(frame.stage, float), pts))
        while self.lasers and self.lasers[0][0] < frame.t - 4 * self.window:
            self.lasers.popleft()
        if self.cfg.publish == "causal":  # LED frames still without a point: now one
            for item in self.pending:
                if item.slot is None and frame.t - item.frame.t <= self.window:
                    self._publish_early(item)
        work, _ = to_workpiece(pts.points_cam, pts.points_cam, self.cal, frame.stage)
        self.laser_recent.append((frame.index, work))
        self.s._publish(laser_image=image, stripes=stripes, laser_work=work,
                        laser_recent=tuple(self.laser_recent))

    def _surface_in_camera(self, stage: NDArray) -> tuple[NDArray, NDArray]:
        """The local surface plane (point, normal) in the camera frame at ``stage``."""
        T = self.cal.T_world_camera
        R, t = T[:3, :3], T[:3, 3]
        p_work, n_work = self.surface_work
        s = stage_xyz(stage)
        if not self.surface_known:  # the working plane, fixed to the world, not the part
            return R.T @ (p_work - t), R.T @ n_work
        return R.T @ (p_work + s - t), R.T @ n_work

    def _publish_early(self, item: _PendingLed) -> None:
        """Publish ``item``'s point from the laser frames received so far in its window
        (before it; or, when there were none or they gave no point, as each later laser
        frame arrives), to be replaced when the window closes."""
        raw = self._fuse(item)
        if raw is not None:
            item.slot = self.raw.append(raw, final=False)

    def _fuse_ready(self, now: float, flush: bool = False) -> None:
        """Fuse the LED frames whose window has closed with every laser frame in it; a
        causal point published before is replaced by this one."""
        while self.pending and (flush or self.pending[0].frame.t + self.window < now):
            item = self.pending.popleft()
            if item.slot is not None and len(self._near(item)) == item.fused_with:
                self.raw.replace(item.slot)  # no laser frame came since it was published:
                continue  # it stands
            raw = self._fuse(item)
            if item.slot is not None:
                self.raw.replace(item.slot, raw)  # (None: the one published stands)
            elif raw is not None:
                self.raw.append(raw)

    def _near(self, item: _PendingLed) -> list[tuple[LaserPoints, NDArray]]:
        """The laser frames received so far within ``item``'s window (points, stage)."""
        return [(pts, st) for t, st, pts in self.lasers if abs(t - item.frame.t) <= self.window]

    def _fuse(self, item: _PendingLed) -> RawPoints | None:
        """The seam points of one LED frame fused with the laser frames received within
        its window (each moved into the LED frame's camera by the stage's displacement),
        in the workpiece frame; None (the reason noted, when fused) when there is none."""
        near = self._near(item)
        if not near:
            return None
        item.fused_with = len(near)
        t0 = time.perf_counter()
        pts = laser_near(near, self.cal, item.frame.stage)
        sp = fuse(item.groove, pts, self.cal, self.cfg.fusion)
        self._time("fusion", t0)
        if not sp.valid:
            self.problem = f"frame {item.frame.index}: {sp.reason}"
            return None
        P, N = to_workpiece(sp.points_cam, sp.normals_cam, self.cal, item.frame.stage)
        k = len(P)
        c = sp.centre if sp.centre >= 0 else k // 2
        if item.frame.index >= self.surface_frame:  # a refined older frame: not newer
            self.surface_work, self.surface_frame = (P[c], N[c]), item.frame.index
        self.surface_known = True
        return RawPoints(P, N, np.full(k, item.frame.t), np.full(k, item.frame.index, np.int64),
                         sp.width_mm, sp.weight, sp.confidence,
                         sp.step_signed_mm if len(sp.step_signed_mm) == k else sp.step_mm)

    def finish(self) -> None:
        self._fuse_ready(float("inf"), flush=True)
        t0 = time.perf_counter()
        self.path = process(self.raw.view().concat(), self.cfg.path)
        self._time("path", t0)


def result_document(session: TeachingSession, state: SessionState | None = None,
                    meta: dict[str, Any] | None = None, *, detections: bool = True
                    ) -> dict[str, Any]:
    """The taught path of a finished session as a ``seamteach-path/1`` document, with
    one ``detections`` entry per LED frame, the raw points, and statistics. Without
    ``detections``, that entry is left empty, for a writer that streams them from
    ``session.detections`` (:func:`core.formats.pathfile.document_text`: a long run's
    detections as Python lists are ten times their text)."""
    from core.formats.pathfile import path_document

    st = state or session.snapshot()
    path = st.path if st.path is not None else process(st.raw_points, session.config.path)
    errors = np.array([e for _, e in st.tracking]) if st.tracking else np.zeros(0)
    stats = {"points": len(path), "raw_points": len(st.raw_points),
             "length_mm": round(path.length_mm, 3), "frames": st.frames,
             "led_frames": st.led_frames, "laser_frames": st.laser_frames,
             "dropped_frames": st.dropped,
             "tracking_error_mean_abs_mm": round(float(np.mean(np.abs(errors))), 5)
             if errors.size else None,
             "fps": round(st.fps, 2),
             "timings_ms": {k: round(v, 3) for k, v in st.timings_ms.items()},
             "end": st.reason}
    if session.calibration is None:
        raise ValueError("the session has not opened its source: no calibration yet")
    doc = {"source": st.source, "calibration": session.calibration.to_dict(),
           "statistics": stats, "smoothing": {
               "spacing_mm": session.config.path.spacing_mm,
               "window_mm": session.config.path.window_mm}}
    doc.update(meta or {})
    return path_document(path, session.detections if detections else (), st.raw_points, doc)
