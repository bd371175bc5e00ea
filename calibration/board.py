"""Chessboard targets: geometry and sub-pixel corner detection.

Board frame {B}: origin at the first inner corner, x along the rows of corners
(``cols`` corners), y along the columns (``rows`` corners), z = 0 on the board (into
the board, right-handed), millimetres.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class Chessboard:
    """A chessboard with ``cols`` × ``rows`` inner corners and squares of ``square_mm``."""

    cols: int
    rows: int
    square_mm: float

    def __post_init__(self) -> None:
        if self.cols < 3 or self.rows < 3:
            raise ValueError(f"a chessboard needs at least 3×3 inner corners, got "
                             f"{self.cols}×{self.rows}")
        if not self.square_mm > 0:
            raise ValueError(f"square size must be positive (mm), got {self.square_mm}")

    @classmethod
    def parse(cls, corners: str, square_mm: float) -> Chessboard:
        """From the usual ``"9x6"`` notation (inner corners per row × per column)."""
        m = re.fullmatch(r"\s*(\d+)\s*[x×X]\s*(\d+)\s*", corners)
        if not m:
            raise ValueError(f"board must be given as COLSxROWS inner corners (e.g. 9x6), "
                             f"got {corners!r}")
        return cls(int(m.group(1)), int(m.group(2)), float(square_mm))

    @property
    def pattern_size(self) -> tuple[int, int]:
        return self.cols, self.rows

    def object_points(self) -> NDArray[np.float32]:
        """Corner positions in the board frame, (cols·rows)×3 mm, in OpenCV's order."""
        grid = np.mgrid[0:self.cols, 0:self.rows].T.reshape(-1, 2)
        pts = np.zeros((grid.shape[0], 3), np.float32)
        pts[:, :2] = grid * self.square_mm
        return pts


@dataclass(frozen=True)
class Corners:
    """Corners found in one image: ``found`` with ``uv`` (N×2 px, OpenCV order), or not
    with a ``reason``."""

    found: bool
    uv: NDArray[np.float64]
    reason: str = ""


#: OpenCV's sample-test settings: cornerSubPix window (5, 5), EPS+COUNT 30 / 0.1.
SUBPIX_WINDOW = (5, 5)
SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 30, 0.1)


def find_corners(image: np.ndarray, board: Chessboard, window: tuple[int, int] = SUBPIX_WINDOW,
                 criteria: tuple[int, int, float] = SUBPIX_CRITERIA) -> Corners:
    """Inner corners of ``board`` in a grey image (H×W uint8/uint16), refined to
    sub-pixel accuracy with ``cv2.cornerSubPix``."""
    if image.ndim != 2:
        raise ValueError(f"board images must be single-channel, got shape {image.shape}")
    grey = image if image.dtype == np.uint8 else cv2.convertScaleAbs(
        image, alpha=255.0 / max(float(image.max()), 1.0))
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    ok, corners = cv2.findChessboardCorners(grey, board.pattern_size, flags=flags)
    if not ok or corners is None:
        return Corners(False, np.zeros((0, 2)),
                       f"no {board.cols}×{board.rows} chessboard found")
    corners = cv2.cornerSubPix(grey, corners.astype(np.float32), window, (-1, -1), criteria)
    return Corners(True, corners.reshape(-1, 2).astype(np.float64))
