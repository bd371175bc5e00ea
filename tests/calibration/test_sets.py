"""Calibration set manifests: clear errors naming the file and field."""

from __future__ import annotations

import json

import numpy as np
import pytest

from calibration.board import Chessboard, find_corners
from calibration.sets import read_handeye_set, read_laser_set, read_robot_set
from core.errors import FormatError
from core.geometry import transforms
from core.sim.board import BoardRenderer, BoardSpec
from core.sim.rig import default_rig


def _write(tmp_path, doc) -> object:
    p = tmp_path / "set.json"
    p.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return p


BOARD = {"cols": 9, "rows": 6, "square_mm": 1.0}


@pytest.mark.parametrize("reader, doc, match", [
    (read_laser_set, "{", "invalid JSON at line 1"),
    (read_laser_set, {"format": "seamteach-handeye-set/1"}, "expected 'seamteach-laser-set/1'"),
    (read_laser_set, {"format": "seamteach-laser-set/2", "board": BOARD, "poses": []},
     "major version 2"),
    (read_laser_set, {"format": "seamteach-laser-set/1", "board": {"cols": 9}, "poses": []},
     "'board' must be"),
    (read_laser_set, {"format": "seamteach-laser-set/1", "board": BOARD, "poses": [{}]},
     r"poses\[0\] needs 'board' and 'laser'"),
    (read_handeye_set, {"format": "seamteach-handeye-set/1", "board": BOARD,
                        "views": [{"file": "a.png", "stage": [1]}]},
     r"views\[0\].stage must be 2 or 3"),
    (read_robot_set, {"format": "seamteach-robot-set/1", "board": BOARD,
                      "views": [{"file": "a.png", "T_base_flange": [[1, 0], [0, 1]]}]},
     r"views\[0\].T_base_flange must be a 4×4"),
])
def test_bad_manifests_name_the_problem(tmp_path, reader, doc, match):
    with pytest.raises(FormatError, match=match):
        reader(_write(tmp_path, doc))


def test_rendered_corners_are_where_the_board_projects():
    rig = default_rig()
    spec = BoardSpec()
    T = transforms.make_transform(np.eye(3), [-4.0, -2.5, 30.0])
    image = BoardRenderer(rig.camera, spec).render(T, np.random.default_rng(0))
    board = Chessboard(spec.cols, spec.rows, spec.square_mm)
    found = find_corners(image, board)
    assert found.found
    truth = rig.camera.project(transforms.apply(T, board.object_points().astype(float)))
    err = found.uv - truth
    # cornerSubPix "pixel-locks" by up to ~0.06 px depending on the corner's sub-pixel
    # phase; nothing systematic beyond that
    assert np.sqrt(np.mean(np.sum(err**2, axis=1))) < 0.09
    assert np.abs(err.mean(axis=0)).max() < 0.06
