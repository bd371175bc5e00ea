"""The guided calibration capture's requests (REST and the console alike): open a
capture of one step, add a view, the robot's pose file."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

#: the calibration steps a capture guides, and where its frames come from
Step = Literal["intrinsics", "laser", "stage", "robot"]
Source = Literal["simulated", "upload", "camera"]
#: the views a capture session holds at most
MAX_VIEWS = 60


class CaptureRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")

    board: str = Field("9x6", pattern=r"^\s*\d{1,2}\s*[x×X]\s*\d{1,2}\s*$",
                       description="inner corners, COLSxROWS")
    square_mm: float = Field(1.0, gt=0, le=500, allow_inf_nan=False)
    step: Step = Field("intrinsics", description=(
        "intrinsics: board views; laser: a board and a laser frame per pose (the light "
        "planes); stage: board views at stage positions and a tool-point view (the "
        "paper's rig); robot: board views with the flange's pose (a sensor on a robot)"))
    source: Source = Field(
        "simulated", description="simulated: the twin presents the board; upload: each "
        "view's frames are posted (any camera); camera: the selected camera's newest "
        "frames (PUT /api/camera)")
    seed: int | None = Field(None, ge=0, le=2**31 - 1, description=(
        "simulated source: the seed of the twin's image noise (default: the capture's "
        "id), to repeat a capture exactly"))


Vec2 = Annotated[list[Annotated[float, Field(allow_inf_nan=False, ge=-1e5, le=1e5)]],
                 Field(min_length=2, max_length=2)]
Matrix4 = Annotated[list[Annotated[list[Annotated[float, Field(
    allow_inf_nan=False, ge=-1e7, le=1e7)]], Field(min_length=4, max_length=4)]],
    Field(min_length=4, max_length=4)]
Png = Annotated[str | None, Field(max_length=40_000_000)]


class ToolPointModel(BaseModel):
    model_config = ConfigDict(extra="forbid")

    board_point_mm: Vec2 = Field(description="the board point touched (board frame, mm)")
    touch_stage: Vec2 = Field(description="the stage position at the touch (mm)")


class ViewRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")

    image_png_base64: Png = Field(None, description=(
        "the board frame as PNG, base64 (upload); omitted on the simulated sensor (the "
        "twin's next view) and from the camera (its newest frame)"))
    laser_png_base64: Png = Field(None, description="laser step, upload: the laser frame "
                                  "of the same pose")
    stage: Vec2 | None = Field(None, description=(
        "stage step: the stage position of the view (mm; uploaded and camera views need "
        "it; on the twin: where it moves the stage, the next grid position when omitted)"))
    tool_point: ToolPointModel | None = Field(None, description=(
        "stage step: this is the tool-point view (the torch tip touched this board point "
        "at that stage position)"))
    T_base_flange: Matrix4 | None = Field(None, description=(
        "robot step: the flange's pose in the robot base (4×4, mm); or later, for all "
        "views, from the robot's pose file (PUT …/poses)"))



class PosesRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")

    poses: list[Matrix4] = Field(max_length=MAX_VIEWS, description=(
        "the robot's pose file: T_base_flange (4×4, mm) of every view, in their order"))
