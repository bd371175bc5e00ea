"""Reading calibration image sets: image files and the JSON manifests of the laser and
hand-eye sets (``seamteach-laser-set/1``, ``seamteach-handeye-set/1``,
``seamteach-robot-set/1``). Paths in a manifest are relative to it.

Laser set: ``{"format", "board": {"cols", "rows", "square_mm"}, "poses": [{"board":
file, "laser": file}, ...]}``. Hand-eye set: ``{"format", "board", "views": [{"file",
"stage": [sx, sy]}], "tool_point": {"board_point_mm": [x, y], "touch_stage": [sx, sy],
"view": {"file", "stage"}}}``. Robot set: ``{"format", "board", "views": [{"file",
"T_base_flange": 4×4 (mm)}], "method": "park"}``.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from calibration.board import Chessboard
from calibration.errors import CalibrationError
from calibration.laser_planes import LaserPose
from core.errors import FormatError, check_format_version
from core.formats.untrusted import read_json_file

LASER_SET = ("seamteach-laser-set", 1)
HANDEYE_SET = ("seamteach-handeye-set", 1)
ROBOT_SET = ("seamteach-robot-set", 1)


def load_images(paths: Iterable[str | Path]) -> list[tuple[str, np.ndarray]]:
    """Grey images (8 or 16 bit) named by their path; every unreadable file is named in
    one :class:`CalibrationError`."""
    out, bad = [], []
    for p in paths:
        path = Path(p)
        img = cv2.imread(str(path), cv2.IMREAD_ANYDEPTH | cv2.IMREAD_GRAYSCALE) \
            if path.is_file() else None
        if img is None:
            bad.append(str(path) + ("" if path.exists() else " (missing)"))
        else:
            out.append((str(path), img))
    if bad:
        raise CalibrationError(f"cannot read {len(bad)} image(s): {', '.join(bad)}")
    return out


def _manifest(path: Path, kind: tuple[str, int]) -> dict[str, Any]:
    doc = read_json_file(path)
    if not isinstance(doc, dict):
        raise FormatError(f"{path}: must be a JSON object")
    check_format_version(doc.get("format"), kind[0], kind[1], str(path))
    return doc


def _board(doc: dict[str, Any], where: Path) -> Chessboard:
    b: Any = doc.get("board")
    try:
        return Chessboard(int(b["cols"]), int(b["rows"]), float(b["square_mm"]))
    except (TypeError, KeyError, ValueError) as exc:
        raise FormatError(f"{where}: 'board' must be {{cols, rows, square_mm}} ({exc})") from None


def _vector(value: Any, n: tuple[int, ...], where: str) -> NDArray[np.float64]:
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise FormatError(f"{where} must be numbers") from None
    if a.ndim != 1 or a.size not in n or not np.all(np.isfinite(a)):
        raise FormatError(f"{where} must be {' or '.join(map(str, n))} finite numbers")
    return a


def _list(doc: dict[str, Any], key: str, where: Path) -> list[dict[str, Any]]:
    items = doc.get(key)
    if not isinstance(items, list) or not all(isinstance(i, dict) for i in items):
        raise FormatError(f"{where}: '{key}' must be a list of objects")
    return items


def read_laser_set(path: str | Path) -> tuple[Chessboard, list[LaserPose]]:
    path = Path(path)
    doc = _manifest(path, LASER_SET)
    board = _board(doc, path)
    files = []
    for i, item in enumerate(_list(doc, "poses", path)):
        if not isinstance(item.get("board"), str) or not isinstance(item.get("laser"), str):
            raise FormatError(f"{path}: poses[{i}] needs 'board' and 'laser' file names")
        files += [path.parent / item["board"], path.parent / item["laser"]]
    images = load_images(files)  # every unreadable file named at once
    poses = [LaserPose(*images[k], *images[k + 1]) for k in range(0, len(images), 2)]
    return board, poses


@dataclass(frozen=True)
class HandEyeSet:
    board: Chessboard
    views: list[tuple[str, NDArray[np.float64], np.ndarray]]  # name, stage, image
    tool_point: tuple[NDArray, NDArray, str, NDArray, np.ndarray] | None
    # (board point mm, touch stage, view name, view stage, view image)


def read_handeye_set(path: str | Path) -> HandEyeSet:
    path = Path(path)
    doc = _manifest(path, HANDEYE_SET)
    board = _board(doc, path)
    views = []
    for i, item in enumerate(_list(doc, "views", path)):
        stage = _vector(item.get("stage"), (2, 3), f"{path}: views[{i}].stage")
        if not isinstance(item.get("file"), str):
            raise FormatError(f"{path}: views[{i}] needs a 'file'")
        [(name, img)] = load_images([path.parent / item["file"]])
        views.append((name, stage, img))
    tp = doc.get("tool_point")
    tool = None
    if tp is not None:
        if not isinstance(tp, dict) or not isinstance(tp.get("view"), dict):
            raise FormatError(f"{path}: 'tool_point' must be {{board_point_mm, "
                              "touch_stage, view: {file, stage}}")
        point = _vector(tp.get("board_point_mm"), (2, 3), f"{path}: tool_point.board_point_mm")
        touch = _vector(tp.get("touch_stage"), (2, 3), f"{path}: tool_point.touch_stage")
        vstage = _vector(tp["view"].get("stage"), (2, 3), f"{path}: tool_point.view.stage")
        if not isinstance(tp["view"].get("file"), str):
            raise FormatError(f"{path}: tool_point.view needs a 'file'")
        [(name, img)] = load_images([path.parent / tp["view"]["file"]])
        tool = (point, touch, name, vstage, img)
    return HandEyeSet(board, views, tool)


def read_robot_set(path: str | Path) -> tuple[Chessboard, list[tuple[str, NDArray, np.ndarray]],
                                               str]:
    path = Path(path)
    doc = _manifest(path, ROBOT_SET)
    board = _board(doc, path)
    views = []
    for i, item in enumerate(_list(doc, "views", path)):
        try:
            T = np.asarray(item.get("T_base_flange"), dtype=np.float64)
        except (TypeError, ValueError):
            T = np.zeros(0)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise FormatError(f"{path}: views[{i}].T_base_flange must be a 4×4 matrix (mm)")
        if not isinstance(item.get("file"), str):
            raise FormatError(f"{path}: views[{i}] needs a 'file'")
        [(name, img)] = load_images([path.parent / item["file"]])
        views.append((name, T, img))
    method = doc.get("method", "park")
    if not isinstance(method, str):
        raise FormatError(f"{path}: 'method' must be a string")
    return board, views, method


def flange_poses(doc: Any, where: str = "poses") -> list[NDArray[np.float64]]:
    """The flange poses of a robot's pose file, one T_base_flange (4×4, mm) per view in
    the views' order: a list of 4×4 matrices, ``{"poses": [...]}``, or a robot set's
    ``{"views": [{"T_base_flange": ...}, ...]}``; :class:`FormatError` naming the entry."""
    items: Any = doc
    key = "poses"
    if isinstance(doc, dict):
        if isinstance(doc.get("poses"), list):
            items = doc["poses"]
        elif isinstance(doc.get("views"), list):
            key = "views"
            items = [v.get("T_base_flange") if isinstance(v, dict) else None
                     for v in doc["views"]]
    if not isinstance(items, list) or not items:
        raise FormatError(f"{where}: a list of 4×4 flange poses (mm), 'poses' or a robot "
                          "set's 'views'")
    out = []
    for i, item in enumerate(items):
        try:
            T = np.asarray(item, dtype=np.float64)
        except (TypeError, ValueError):
            T = np.zeros(0)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise FormatError(f"{where}: {key}[{i}] must be a 4×4 matrix (mm)")
        R = T[:3, :3]
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-4) or np.linalg.det(R) < 0 \
                or not np.allclose(T[3], [0, 0, 0, 1]):
            raise FormatError(f"{where}: {key}[{i}] is not a rigid transform (its rotation "
                              "must be orthonormal, its last row 0 0 0 1)")
        out.append(T)
    return out
