"""Guided calibration capture, the three steps of ``seamteach calibrate`` from the console
or over REST: a capture session of one **step** — ``intrinsics`` (board views),
``laser`` (each view a board image and a laser image at one pose), ``stage`` (the
paper's rig: board views at stage positions, one of them the tool-point view) or
``robot`` (a sensor carried by a robot: board views with the flange's pose, given per
view or later from the robot's pose file) — collects views from its **source**:

- ``simulated``: the twin presents the board as an operator would (the intrinsics'
  guided poses, the board under the laser cross at turning tilts and depths, the stage
  stepping through a 3×3 grid and then the tool-point step, a robot moving the sensor
  over the board);
- ``upload``: a client posts each frame (PNG) with what goes with it;
- ``camera``: the newest frames of the selected camera (``PUT /api/camera``): its
  LED frame, for the laser step also the laser frame after it (the stage step's
  position is sent with the view, as the stage controller shows it).

It says per view whether the board was found (and why not), where in the image corners
have been seen and which regions are still empty, and solves the step: a new calibration
version (not activated: its change against the one in use comes with it) with the
residuals per view and the views rejected and why. Sessions live in memory (at most
:data:`MAX_SESSIONS`, at most :data:`MAX_VIEWS` views each)."""

from __future__ import annotations

import base64
import itertools
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from sqlalchemy.orm import Session

from backend import calibrations
from backend.errors import Busy, Conflict, Invalid, NotFound
from backend.schemas.captures import MAX_VIEWS, Source, Step
from backend.teaching.service import TeachingService
from calibration.board import Chessboard, find_corners
from calibration.coverage import coverage
from calibration.errors import CalibrationError
from calibration.hand_eye import HAND_EYE_METHODS, robot_hand_eye, robot_residuals, stage_hand_eye
from calibration.intrinsics import calibrate_intrinsics
from calibration.laser_planes import LaserPose, board_pose, calibrate_laser_planes
from calibration.sets import flange_poses
from calibration.uncertainty import SEAM_REGION, uncertainty_document
from core.errors import FormatError
from core.formats.calibfile import Calibration
from core.formats.untrusted import check_image_size
from core.teach.preview import PreviewState

MAX_SESSIONS = 4
#: how long a camera view waits for fresh frames (s)
CAMERA_WAIT_S = 5.0

#: the quality keys each step writes (a step's new version drops the old ones)
STEP_KEYS: dict[str, tuple[str, ...]] = {
    "intrinsics": ("reprojection_rms_px", "intrinsics_views", "intrinsics_view_names",
                   "intrinsics_std", "residual_px", "projection_uncertainty_px"),
    "laser": ("laser_plane_rms_mm", "laser_plane_uncertainty", "laser_plane_views"),
    "stage": ("hand_eye", "hand_eye_displacement_rms_mm", "hand_eye_views"),
    "robot": ("hand_eye", "hand_eye_displacement_rms_mm", "hand_eye_views")}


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
    _poses: list[np.ndarray] | None = None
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


def decode_png(data: str, calibration: Calibration, name: str = "image_png_base64"
               ) -> np.ndarray:
    """A base64 PNG as a grey image of the camera's size (the size read from the header
    before anything is decoded: no decompression bomb); :class:`Invalid` naming ``name``."""
    try:
        raw = base64.b64decode(data, validate=True)
    except ValueError:
        raise Invalid(f"{name}: not base64") from None
    if raw[:8] != b"\x89PNG\r\n\x1a\n" or len(raw) < 24 or raw[12:16] != b"IHDR":
        raise Invalid(f"{name}: not a PNG image")
    width, height = int.from_bytes(raw[16:20], "big"), int.from_bytes(raw[20:24], "big")
    try:
        check_image_size(width, height, name)
    except ValueError as exc:
        raise Invalid(str(exc)) from None
    _camera_size(width, height, calibration, name)  # the header, before any decoding
    img = cv2.imdecode(np.frombuffer(raw, np.uint8), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise Invalid(f"{name}: not an image OpenCV can read")
    _camera_size(img.shape[1], img.shape[0], calibration, name)
    return img


def _camera_size(width: int, height: int, calibration: Calibration, name: str) -> None:
    if (width, height) != tuple(calibration.camera.image_size):
        raise Invalid(f"{name}: {width}×{height}, the camera's images are "
                      f"{calibration.camera.image_size[0]}×"
                      f"{calibration.camera.image_size[1]}")


def view_input(body: Any, calibration: Calibration) -> ViewInput:
    """A view request's parts (``backend.schemas.captures.ViewRequest``) as arrays: the
    PNGs decoded and checked, the flange pose checked rigid."""
    return ViewInput(
        image=None if body.image_png_base64 is None else
        decode_png(body.image_png_base64, calibration),
        laser=None if body.laser_png_base64 is None else
        decode_png(body.laser_png_base64, calibration, "laser_png_base64"),
        stage=None if body.stage is None else np.array(body.stage),
        tool_point=None if body.tool_point is None else ToolPoint(
            np.array(body.tool_point.board_point_mm), np.array(body.tool_point.touch_stage)),
        T_base_flange=None if body.T_base_flange is None else
        _rigid(body.T_base_flange, "T_base_flange"))


def _rigid(value: Any, name: str) -> np.ndarray:
    try:
        [T] = flange_poses([value], name)
    except FormatError as exc:
        raise Invalid(str(exc).replace(f"{name}: poses[0]", name)) from None
    return T


#: the newest frames of the selected camera's preview (None: no camera selected)
CameraFrames = Callable[[], PreviewState | None]


def add_view(cap: Capture, calibration: Calibration, given: ViewInput | None = None,
             camera: CameraFrames | None = None) -> dict[str, Any]:
    """Add a view from the session's source (see the module). Returns the session's
    status."""
    given = given or ViewInput()
    with cap.lock:
        if len(cap.views) >= MAX_VIEWS:
            raise Conflict(f"a capture session holds at most {MAX_VIEWS} views: solve it")
        k = len(cap.views)
        if cap.source == "simulated":
            view = _twin_view(cap, k, given)
        elif cap.source == "camera":
            view = _camera_view(cap, k, given, camera)
        else:
            view = _uploaded_view(cap, k, given)
        cap.views.append(view)
        return cap.status(calibration)


def _found(cap: Capture, name: str, image: np.ndarray, **extra: Any) -> View:
    corners = find_corners(image, cap.board)
    view = View(name, image, corners.uv if corners.found else None, corners.reason, **extra)
    if view.laser is not None:
        from core.vision.laser import extract_lines

        view.stripes = len([s for s in extract_lines(view.laser, 2) if len(s.uv) >= 10])
    return view


def _uploaded_view(cap: Capture, k: int, given: ViewInput) -> View:
    if given.image is None:
        raise Invalid("image_png_base64: this capture's source needs the frame uploaded")
    return _found(cap, f"view {k + 1}", given.image, **_step_extras(cap, given))


def _step_extras(cap: Capture, given: ViewInput) -> dict[str, Any]:
    """The step's own parts of a view from what was sent (a camera's frame carries no
    trustworthy stage position without a stage driver: the stage step needs it sent)."""
    if cap.step == "laser":
        if given.laser is None:
            raise Invalid("laser_png_base64: the laser step needs the laser frame of the "
                          "same pose")
        return {"laser": given.laser}
    if cap.step == "stage":
        if given.stage is None:
            raise Invalid("stage: the stage step needs the stage position of the view (mm, "
                          "as the stage controller shows it)")
        return {"stage": given.stage, "tool_point": given.tool_point}
    if cap.step == "robot":
        return {"T_base_flange": given.T_base_flange}
    return {}


def _camera_view(cap: Capture, k: int, given: ViewInput, camera: CameraFrames | None
                 ) -> View:
    """The selected camera's next fresh LED frame (and, for the laser step, the laser
    frame after it), waiting up to :data:`CAMERA_WAIT_S`."""
    if camera is None:
        raise Conflict("no camera on this server: select one (PUT /api/camera)")
    deadline = time.monotonic() + CAMERA_WAIT_S
    while True:
        state = camera()
        if state is None:
            raise Conflict("no camera selected: select one (PUT /api/camera)")
        led, laser = state.led, state.laser
        fresh = led is not None and led.index > cap._last_frame and led.image is not None
        if fresh and cap.step == "laser":
            fresh = laser is not None and laser.image is not None and \
                laser.index > led.index  # type: ignore[union-attr]
        if fresh:
            break
        if time.monotonic() > deadline:
            raise Conflict("the camera sent no new frame in "
                           f"{CAMERA_WAIT_S:.0f} s" + (f": {state.error}" if state.error
                                                        else ""))
        time.sleep(0.02)
    assert led is not None and led.image is not None
    cap._last_frame = max(led.index, laser.index if laser is not None else -1)
    image = _grey8(led.image)
    extra = _step_extras(cap, ViewInput(
        None, _grey8(laser.image) if cap.step == "laser" and laser is not None
        and laser.image is not None else None,
        given.stage, given.tool_point, given.T_base_flange))
    return _found(cap, f"view {k + 1}", image, **extra)


def _grey8(image: np.ndarray) -> np.ndarray:
    if image.dtype == np.uint16:
        return (image >> 8).astype(np.uint8)
    return image


def _twin_view(cap: Capture, k: int, given: ViewInput) -> View:
    from core.sim.board import BoardRenderer, BoardSpec
    from core.sim.calibset import (
        STAGE_GRID,
        guided_laser_poses,
        guided_poses,
        render_laser_pose,
        robot_twin,
        stage_view,
        tool_point,
    )
    from core.sim.rig import default_rig

    rig = default_rig()
    spec = BoardSpec(cap.board.cols, cap.board.rows, cap.board.square_mm)
    rng = np.random.default_rng([cap.id if cap.seed is None else cap.seed, k])
    name = f"view {k + 1}"
    renderer = BoardRenderer(rig.camera, spec)
    if cap.step == "laser":
        if cap._poses is None:
            cap._poses = guided_laser_poses(rig, spec, 12)
        board, laser = render_laser_pose(rig, spec, cap._poses[k % len(cap._poses)], rng)
        return _found(cap, name, board, laser=laser)
    if cap.step == "stage":
        # the 3×3 grid, then the tool-point step (the twin knows where the tip touched)
        if k == len(STAGE_GRID):
            point, touch, view_stage = tool_point(rig, spec)
            return _found(cap, name + " (tool point)",
                          renderer.render(stage_view(rig, spec, view_stage), rng),
                          stage=view_stage, tool_point=ToolPoint(point, touch))
        where = given.stage if given.stage is not None else \
            np.array(STAGE_GRID[k % len(STAGE_GRID)], float)
        return _found(cap, name, renderer.render(stage_view(rig, spec, where), rng),
                      stage=where)
    if cap._poses is None:
        cap._poses = guided_poses(rig, spec, MAX_VIEWS)
    pose = cap._poses[k % len(cap._poses)]
    view = _found(cap, name, renderer.render(pose, rng))
    if cap.step == "robot":  # the robot reports where its flange was
        view.T_base_flange = given.T_base_flange if given.T_base_flange is not None \
            else robot_twin().flange_for(pose)
    return view


def set_flange_poses(cap: Capture, calibration: Calibration, document: Any,
                     where: str = "poses") -> dict[str, Any]:
    """The robot's pose file: one T_base_flange (4×4 mm) per view, in the views' order
    (the robot recorded where it was for each picture), in any form
    :func:`calibration.sets.flange_poses` reads; :class:`Invalid` naming ``where``."""
    try:
        poses = flange_poses(document, where)
    except FormatError as exc:
        raise Invalid(str(exc)) from None
    with cap.lock:
        if cap.step != "robot":
            raise Invalid(f"{where}: flange poses belong to a robot step's capture")
        if len(poses) != len(cap.views):
            raise Invalid(f"{where}: {len(poses)} flange poses for {len(cap.views)} views (one "
                          "per view, in their order)")
        for v, T in zip(cap.views, poses, strict=True):
            v.T_base_flange = np.asarray(T, np.float64)
        return cap.status(calibration)


def solve(db: Session, service: TeachingService, path: Path, cap: Capture,
          calibration: Calibration, author: str = "", method: str = "park"
          ) -> dict[str, Any]:
    """Solve the session's step (see the module): stored as a new calibration version
    with the other parts kept from the one in use, not activated."""
    with cap.lock:
        views = list(cap.views)
    if not views:
        raise Invalid("views: add board views first")
    solver = {"intrinsics": _solve_intrinsics, "laser": _solve_laser,
              "stage": _solve_stage, "robot": _solve_robot}[cap.step]
    try:
        doc, answer, note = solver(cap, views, calibration, method)
    except CalibrationError as exc:
        raise Invalid(f"views: {exc}") from None
    row = calibrations.store(db, service, path, doc, author=author,
                             note=f"guided capture {cap.id}: {note}", activate=False)
    return {"version": row.id, "step": cap.step, **answer,
            "change": calibrations.change_to_active(db, path, row)}


def _document(calibration: Calibration, step: str, quality: dict[str, Any], **parts: Any
              ) -> dict[str, Any]:
    """The calibration in use with the step's parts and quality keys replaced."""
    extras = {k: v for k, v in calibration.extras.items() if k not in STEP_KEYS[step]}
    return Calibration(parts.get("camera", calibration.camera),
                       parts.get("laser_planes", calibration.laser_planes),
                       parts.get("T_world_camera", calibration.T_world_camera),
                       {**extras, **quality}).to_dict()


def _rejected(views: Sequence[View]) -> dict[str, str]:
    return {v.name: f"no board: {v.reason}" for v in views if v.corners is None}


def _solve_intrinsics(cap: Capture, views: Sequence[View], calibration: Calibration,
                      _method: str) -> tuple[dict[str, Any], dict[str, Any], str]:
    result = calibrate_intrinsics([(v.name, v.image) for v in views], cap.board)
    if result.covariance is None or result.projection is None:
        raise CalibrationError("; ".join(result.warnings))
    doc = _document(calibration, "intrinsics", {
        "reprojection_rms_px": round(result.rms_px, 5),
        "intrinsics_views": len(result.views),
        "intrinsics_view_names": [v.name for v in result.views],
        **uncertainty_document(result.covariance, result.projection)},
        camera=result.camera)
    w, h = result.camera.image_size
    p = result.projection
    answer = {
        "rms_px": round(result.rms_px, 5),
        "views": [{"name": v.name, "rms_px": round(v.rms_px, 5)} for v in result.views],
        "rejected": result.rejected, "warnings": list(result.warnings),
        "intrinsics": {"fx": result.camera.fx, "fy": result.camera.fy,
                       "cx": result.camera.cx, "cy": result.camera.cy},
        "std": {k: result.covariance.of(k) for k in ("fx", "fy", "cx", "cy")},
        "projection_px": {"centre": round(p.at(w / 2, h / 2), 5),
                          "seam": round(p.worst_in(SEAM_REGION, (w, h)), 5),
                          "worst": round(float(p.sigma_px.max()), 5),
                          "needed": None if result.needed_px is None
                          else round(result.needed_px, 5)},
        "projection_map": {"u": p.u.tolist(), "v": p.v.tolist(),
                           "sigma": np.round(p.sigma_px, 5).tolist(),
                           "seam_region": list(SEAM_REGION), "image_size": [w, h]},
        "notes": ["the laser planes and the hand-eye were measured with the old "
                  "intrinsics: recalibrate them"] if calibration.laser_planes else []}
    return doc, answer, f"intrinsics from {len(result.views)} views"


def _solve_laser(cap: Capture, views: Sequence[View], calibration: Calibration,
                 _method: str) -> tuple[dict[str, Any], dict[str, Any], str]:
    poses = [LaserPose(v.name, v.image, v.name + " (laser)", v.laser) for v in views
             if v.laser is not None]
    result = calibrate_laser_planes(poses, cap.board, calibration.camera)
    quality: dict[str, Any] = {"laser_plane_rms_mm": [round(f.rms_mm, 6)
                                                      for f in result.planes],
                               "laser_plane_views": list(result.per_pose)}
    if all(f.uncertainty is not None for f in result.planes):
        quality["laser_plane_uncertainty"] = [
            {k: round(float(x), 6) for k, x in vars(f.uncertainty).items()}
            for f in result.planes]
    doc = _document(calibration, "laser", quality,
                    laser_planes=tuple(f.plane for f in result.planes))
    answer = {
        "planes": [{"normal": f.plane.normal.tolist(), "d_mm": f.plane.d,
                    "rms_mm": round(f.rms_mm, 6), "points": f.points, "rejected": f.rejected,
                    "poses": f.poses,
                    "uncertainty": None if f.uncertainty is None else
                    {k: round(float(x), 6) for k, x in vars(f.uncertainty).items()}}
                   for f in result.planes],
        "views": [{"name": n, "rms_mm": [round(x, 6) for x in r]}
                  for n, r in result.per_pose.items()],
        "rejected": result.skipped, "warnings": list(result.warnings), "notes": []}
    return doc, answer, f"laser planes from {len(result.per_pose)} poses"


def _solve_stage(cap: Capture, views: Sequence[View], calibration: Calibration,
                 _method: str) -> tuple[dict[str, Any], dict[str, Any], str]:
    found = [v for v in views if v.corners is not None and v.stage is not None]
    tools = [v for v in found if v.tool_point is not None]
    grid = [v for v in found if v.tool_point is None]
    if not tools:
        raise CalibrationError("no tool-point view: the translation needs one (touch a "
                               "board corner with the torch tip, then bring it under the "
                               "camera)")
    tool = tools[-1]
    cam = calibration.camera
    poses = [board_pose(v.corners, cap.board, cam) for v in grid]  # type: ignore[arg-type]
    assert tool.tool_point is not None and tool.corners is not None and tool.stage is not None
    result = stage_hand_eye([v.stage for v in grid], poses,  # type: ignore[misc]
                            tool.tool_point.board_point_mm, tool.tool_point.touch_stage,
                            tool.stage, board_pose(tool.corners, cap.board, cam))
    doc = _document(calibration, "stage", {
        "hand_eye": "stage rig", "hand_eye_displacement_rms_mm":
        round(result.displacement_rms_mm, 6),
        "hand_eye_views": [v.name for v in grid] + [tool.name]},
        T_world_camera=result.T_world_camera)
    rejected = _rejected(views)
    rejected.update({v.name: "an older tool-point view (the last one is used)"
                     for v in tools[:-1]})
    answer = {"T_world_camera": result.T_world_camera.tolist(),
              "displacement_rms_mm": round(result.displacement_rms_mm, 6),
              "board_rotation_deg": round(result.board_rotation_deg, 5),
              "tool_point_view": tool.name,
              "views": [{"name": v.name, "stage": v.stage.tolist(),  # type: ignore[union-attr]
                         "residual_mm": round(r, 6)}
                        for v, r in zip(grid, result.per_view_mm, strict=True)],
              "rejected": rejected, "warnings": list(result.warnings), "notes": []}
    return doc, answer, f"hand-eye (stage) from {len(grid)} views and a tool point"


def _solve_robot(cap: Capture, views: Sequence[View], calibration: Calibration,
                 method: str) -> tuple[dict[str, Any], dict[str, Any], str]:
    if method not in HAND_EYE_METHODS:
        raise CalibrationError(f"method: one of {', '.join(HAND_EYE_METHODS)}")
    found = [v for v in views if v.corners is not None]
    missing = [v.name for v in found if v.T_base_flange is None]
    if missing:
        raise CalibrationError(f"no flange pose for {', '.join(missing)}: send the robot's "
                               "pose file")
    cam = calibration.camera
    boards = [board_pose(v.corners, cap.board, cam) for v in found]  # type: ignore[arg-type]
    flanges = [v.T_base_flange for v in found]
    T = robot_hand_eye(flanges, boards, method)  # type: ignore[arg-type]
    residuals = robot_residuals(T, flanges, boards)  # type: ignore[arg-type]
    rms = float(np.sqrt(np.mean([r[0] ** 2 for r in residuals])))
    doc = _document(calibration, "robot", {"hand_eye": f"robot flange ({method})",
                                           "hand_eye_displacement_rms_mm": round(rms, 6),
                                           "hand_eye_views": [v.name for v in found]},
                    T_world_camera=T)
    answer = {"T_flange_camera": T.tolist(), "method": method,
              "board_scatter_rms_mm": round(rms, 6),
              "views": [{"name": v.name, "residual_mm": round(mm, 6),
                         "residual_deg": round(deg, 5)}
                        for v, (mm, deg) in zip(found, residuals, strict=True)],
              "rejected": _rejected(views), "warnings": [],
              "notes": ["stored as T_world_camera: the world frame moves with the flange"]}
    return doc, answer, f"hand-eye (robot, {method}) from {len(found)} views"


def camera_frames(service: TeachingService) -> CameraFrames | None:
    """The selected camera's newest frames through the idle preview (kept watched while
    a view waits); a session running has the camera: 409."""
    preview = service.preview
    if preview is None:
        return None

    def frames() -> PreviewState | None:
        if service.running():
            raise Busy("a teaching session is running: the camera is in use")
        if getattr(preview, "selected", None) is None:
            return None
        preview.watch(CAMERA_WAIT_S + 1.0)
        return preview.latest.get()

    return frames
