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

from backend.services.captures.session import (
    MAX_SESSIONS,
    Capture,
    Captures,
    ToolPoint,
    View,
    ViewInput,
)
from backend.services.captures.solve import STEP_KEYS, solve
from backend.services.captures.views import (
    CAMERA_WAIT_S,
    CameraFrames,
    add_view,
    camera_frames,
    decode_png,
    set_flange_poses,
    view_input,
)

__all__ = ["CAMERA_WAIT_S", "MAX_SESSIONS", "STEP_KEYS", "CameraFrames", "Capture", "Captures",
           "ToolPoint", "View", "ViewInput", "add_view", "camera_frames", "decode_png",
           "set_flange_poses", "solve", "view_input"]
