"""Where in the image a set of board views has put corners, and what is missing: the
image in 5×5 regions (the grid the intrinsics' coverage warning uses), each seen or
not, the empty ones named for the operator ("add views near the top-left corner"), and
the spread of the board's tilts (focal length and principal point need tilted views)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

CELLS = 5
_ROWS = ("top", "upper", "middle", "lower", "bottom")
_COLS = ("left", "left of centre", "centre", "right of centre", "right")


def region_name(row: int, col: int) -> str:
    """The operator's name of a cell of the 5×5 grid (row, column from the top left)."""
    if row in (0, CELLS - 1) and col in (0, CELLS - 1):
        return f"{_ROWS[row]}-{_COLS[col]} corner"
    return f"{_ROWS[row]} {_COLS[col]}" if (row, col) != (2, 2) else "centre"


@dataclass(frozen=True)
class Coverage:
    """``seen`` 5×5 (rows top to bottom, columns left to right: a corner fell there),
    ``counts`` 5×5 (corners per region), ``missing`` the empty regions' names, ``hint``
    what to do next ("" when the image is covered), ``tilts_deg`` per view (the board's
    tilt toward the camera, when poses are known)."""

    seen: NDArray[np.bool_]
    counts: NDArray[np.int64]
    missing: tuple[str, ...]
    hint: str
    tilts_deg: tuple[float, ...]


def coverage(corners_uv: Sequence[NDArray], image_size: tuple[int, int],
             poses: Sequence[NDArray] = ()) -> Coverage:
    """The coverage of the corners (each view N×2 px) over an image of ``image_size``
    (w, h); ``poses`` T_camera_board of the views (4×4) for the tilts."""
    w, h = image_size
    counts = np.zeros((CELLS, CELLS), np.int64)
    for uv in corners_uv:
        uv = np.asarray(uv, float).reshape(-1, 2)
        col = np.clip((uv[:, 0] * CELLS // w).astype(int), 0, CELLS - 1)
        row = np.clip((uv[:, 1] * CELLS // h).astype(int), 0, CELLS - 1)
        np.add.at(counts, (row, col), 1)
    seen = counts > 0
    missing = tuple(region_name(r, c) for r in range(CELLS) for c in range(CELLS)
                    if not seen[r, c])
    tilts = tuple(float(np.degrees(np.arccos(min(1.0, abs(float(T[2, 2]))))))
                  for T in poses)
    if missing:
        corners = [m for m in missing if m.endswith("corner")]
        first = (corners or list(missing))[:3]
        hint = "add views near the " + ", the ".join(first) + (
            f" (and {len(missing) - len(first)} more regions)" if len(missing) > len(first)
            else "")
    elif tilts and max(tilts) < 20.0:
        hint = "tilt the board 20–45° toward the camera in some views"
    else:
        hint = ""
    return Coverage(seen, counts, missing, hint, tilts)
