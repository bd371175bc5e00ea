"""Where a capture's views come from: a client's upload (PNG checked before it is
decoded), the selected camera's newest frames, or the twin (:mod:`.twin`); and the robot
step's flange poses."""

from __future__ import annotations

import base64
import time
from collections.abc import Callable
from typing import Any

import cv2
import numpy as np

from backend.errors import Busy, Conflict, Invalid
from backend.schemas.captures import MAX_VIEWS
from backend.services.captures.session import Capture, ToolPoint, View, ViewInput, detect_view
from backend.services.captures.twin import twin_view
from backend.services.teaching.service import TeachingService
from calibration.sets import flange_poses
from core.errors import FormatError
from core.formats.calibfile import Calibration
from core.formats.untrusted import check_image_size
from core.teach.preview import PreviewState

#: how long a camera view waits for fresh frames (s)
CAMERA_WAIT_S = 5.0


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
            view = twin_view(cap, k, given)
        elif cap.source == "camera":
            view = _camera_view(cap, k, given, camera)
        else:
            view = _uploaded_view(cap, k, given)
        cap.views.append(view)
        return cap.status(calibration)


def _uploaded_view(cap: Capture, k: int, given: ViewInput) -> View:
    if given.image is None:
        raise Invalid("image_png_base64: this capture's source needs the frame uploaded")
    return detect_view(cap, f"view {k + 1}", given.image, **_step_extras(cap, given))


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
    return detect_view(cap, f"view {k + 1}", image, **extra)


def _grey8(image: np.ndarray) -> np.ndarray:
    if image.dtype == np.uint16:
        return (image >> 8).astype(np.uint8)
    return image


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
