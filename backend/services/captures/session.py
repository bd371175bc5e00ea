"""A guided capture session in memory: its views (each with the board found or why not),
what the step still needs, the coverage, and the server's sessions
(:data:`MAX_SESSIONS` at most)."""

from __future__ import annotations

import itertools
import threading
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from backend.errors import Conflict, Invalid, NotFound
from backend.schemas.captures import Source, Step
from backend.services.teaching.service import TeachingService
from calibration.board import Chessboard, find_corners
from calibration.coverage import coverage
from calibration.errors import CalibrationError
from calibration.laser_planes import board_pose
from core.formats.calibfile import Calibration

MAX_SESSIONS = 4


@dataclass(frozen=True)
class ToolPoint:
    """The tool-point step of the stage hand-eye: the board point the torch tip was
    touched to (board frame, mm) and the stage position at the touch (mm)."""

    board_point_mm: NDArray[np.float64]
    touch_stage: NDArray[np.float64]


@dataclass
class View:
    """One view: the board image (H×W grey) with its corners (N×2 px, None when not
    found, ``reason`` why), and per step: the laser image, the stage position (sx, sy
    mm), the tool point, the flange's pose T_base_flange (4×4 mm)."""

    name: str
    image: np.ndarray
    corners: NDArray[np.float64] | None
    reason: str
    laser: np.ndarray | None = None
    stripes: int | None = None
    stage: NDArray[np.float64] | None = None
    tool_point: ToolPoint | None = None
    T_base_flange: NDArray[np.float64] | None = None


@dataclass(frozen=True)
class ViewInput:
    """What a client sends with a view (each optional; which are needed depends on the
    step and the source): the board frame, the laser frame, the stage position, the
    tool point, the flange pose."""

    image: np.ndarray | None = None
    laser: np.ndarray | None = None
    stage: NDArray[np.float64] | None = None
    tool_point: ToolPoint | None = None
    T_base_flange: NDArray[np.float64] | None = None


@dataclass
class Capture:
    """One capture session (see the module)."""

    id: int
    board: Chessboard
    source: Source
    step: Step = "intrinsics"
    views: list[View] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)
    #: the twin's image noise (simulated source; None: the capture's id)
    seed: int | None = None
    _last_frame: int = -1

    def status(self, calibration: Calibration) -> dict[str, Any]:
        found = [v.corners for v in self.views if v.corners is not None]
        poses = []
        for c in found:
            try:
                poses.append(board_pose(c, self.board, calibration.camera))
            except CalibrationError:
                continue
        cov = coverage(found, calibration.camera.image_size, poses)
        return {"id": self.id, "step": self.step, "source": self.source,
                "board": {"cols": self.board.cols, "rows": self.board.rows,
                          "square_mm": self.board.square_mm},
                "views": [_view_status(v) for v in self.views],
                "coverage": {"seen": cov.seen.tolist(), "counts": cov.counts.tolist(),
                             "missing": list(cov.missing), "hint": cov.hint},
                "tilts_deg": [round(t, 1) for t in cov.tilts_deg],
                "needs": self.needs()}

    def needs(self) -> list[str]:
        """What the step still needs before it can be solved (empty: ready)."""
        found = [v for v in self.views if v.corners is not None]
        out = []
        least = {"intrinsics": 3, "laser": 3, "stage": 3, "robot": 3}[self.step]
        usable = [v for v in found if self.step != "stage" or v.tool_point is None]
        if len(usable) < least:
            out.append(f"{least - len(usable)} more view(s) with the board")
        if self.step == "laser":
            short = [v.name for v in found if v.stripes is not None and v.stripes < 2]
            if short:
                out.append(f"the laser lines on the board in {', '.join(short)}")
        if self.step == "stage" and not any(v.tool_point is not None for v in found):
            out.append("the tool-point view (touch a board corner with the torch tip, "
                       "then bring it under the camera)")
        if self.step == "robot":
            missing = [v.name for v in found if v.T_base_flange is None]
            if missing:
                out.append(f"the flange pose of {', '.join(missing)} (the robot's pose file)")
        return out


def _view_status(v: View) -> dict[str, Any]:
    out: dict[str, Any] = {"name": v.name, "found": v.corners is not None, "reason": v.reason,
                           "corners": 0 if v.corners is None else len(v.corners)}
    if v.laser is not None:
        out["stripes"] = v.stripes
    if v.stage is not None:
        out["stage"] = [round(float(x), 4) for x in v.stage]
    if v.tool_point is not None:
        out["tool_point"] = {"board_point_mm": v.tool_point.board_point_mm.tolist(),
                             "touch_stage": v.tool_point.touch_stage.tolist()}
    if v.T_base_flange is not None or v.corners is not None:
        out["flange_pose"] = v.T_base_flange is not None
    return out


class Captures:
    """The server's capture sessions."""

    def __init__(self) -> None:
        self._sessions: dict[int, Capture] = {}
        self._ids = itertools.count(1)
        self._lock = threading.Lock()

    def open(self, board: Chessboard, source: Source, step: Step = "intrinsics",
             seed: int | None = None) -> Capture:
        with self._lock:
            if len(self._sessions) >= MAX_SESSIONS:
                oldest = min(self._sessions)
                del self._sessions[oldest]  # the oldest gives way
            cap = Capture(next(self._ids), board, source, step, seed=seed)
            self._sessions[cap.id] = cap
            return cap

    def open_request(self, body: Any, service: TeachingService) -> Capture:
        """Open the capture a request asks for (``backend.schemas.captures
        .CaptureRequest``): the board checked (:class:`Invalid` naming it), a camera's
        capture only with a camera selected (:class:`Conflict`)."""
        try:
            board = Chessboard.parse(body.board, body.square_mm)
        except ValueError as exc:
            raise Invalid(f"board: {exc}") from None
        if board.cols < 3 or board.rows < 3:
            raise Invalid("board: at least 3×3 inner corners")
        if body.source == "camera" and service.selected_camera is None:
            raise Conflict("source: no camera selected (PUT /api/camera)")
        return self.open(board, body.source, body.step, body.seed)

    def get(self, capture_id: int) -> Capture:
        found = self._sessions.get(capture_id)
        if found is None:
            raise NotFound(f"no capture session {capture_id}")
        return found

    def close(self, capture_id: int) -> None:
        with self._lock:
            if self._sessions.pop(capture_id, None) is None:
                raise NotFound(f"no capture session {capture_id}")


def detect_view(cap: Capture, name: str, image: np.ndarray, **extra: Any) -> View:
    """The view named ``name`` of ``image`` (H×W grey) with the board's corners found
    (or why not) and, with a laser image in ``extra``, its stripes counted."""
    corners = find_corners(image, cap.board)
    view = View(name, image, corners.uv if corners.found else None, corners.reason, **extra)
    if view.laser is not None:
        from core.vision.laser import extract_lines

        view.stripes = len([s for s in extract_lines(view.laser, 2) if len(s.uv) >= 10])
    return view
