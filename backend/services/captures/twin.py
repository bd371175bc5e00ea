"""The twin as a capture's source: the board presented as an operator would (the guided
poses of the intrinsics, the board under the laser cross, the stage's 3×3 grid and its
tool point, a robot moving the sensor over the board), one view per call."""

from __future__ import annotations

import functools

import numpy as np

from backend.schemas.captures import MAX_VIEWS
from backend.services.captures.session import Capture, ToolPoint, View, ViewInput, detect_view
from core.sim.board import BoardSpec
from core.sim.calibset import STAGE_GRID, TwinViews, robot_twin
from core.sim.rig import default_rig


@functools.lru_cache(maxsize=8)
def _twin(cols: int, rows: int, square_mm: float) -> TwinViews:
    return TwinViews(default_rig(), BoardSpec(cols, rows, square_mm), views=MAX_VIEWS)


def twin_view(cap: Capture, k: int, given: ViewInput) -> View:
    """The capture's view ``k`` rendered by the twin (its image noise from the capture's
    seed, or its id, and ``k``); a stage position or flange pose in ``given`` replaces the
    twin's own."""
    twin = _twin(cap.board.cols, cap.board.rows, cap.board.square_mm)
    rng = np.random.default_rng([cap.id if cap.seed is None else cap.seed, k])
    name = f"view {k + 1}"
    if cap.step == "laser":
        board, laser = twin.laser_view(k, rng)
        return detect_view(cap, name, board, laser=laser)
    if cap.step == "stage":
        # the 3×3 grid, then the tool-point step (the twin knows where the tip touched)
        if k == len(STAGE_GRID):
            image, point, touch, where = twin.tool_point_view(rng)
            return detect_view(cap, name + " (tool point)", image, stage=where,
                               tool_point=ToolPoint(point, touch))
        where = given.stage if given.stage is not None else \
            np.array(STAGE_GRID[k % len(STAGE_GRID)], float)
        return detect_view(cap, name, twin.stage_view(where, rng), stage=where)
    image, pose = twin.board_view(k, rng)
    view = detect_view(cap, name, image)
    if cap.step == "robot":  # the robot reports where its flange was
        view.T_base_flange = given.T_base_flange if given.T_base_flange is not None \
            else robot_twin().flange_for(pose)
    return view
