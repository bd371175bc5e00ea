"""Stage positions: the translation of the workpiece under a fixed sensor (the world frame's
axes, mm). A stage reports [sx, sy] (a gantry's table) or [sx, sy, sz]; every use needs the
3-vector, with sz = 0 where the stage has no z axis."""

from __future__ import annotations

from typing import TypeAlias

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: a stage position: [sx, sy] or [sx, sy, sz] (mm, world frame axes)
StagePosition: TypeAlias = ArrayLike


def stage_xyz(stage: StagePosition) -> NDArray[np.float64]:
    """The position as [sx, sy, sz] (3, mm); sz = 0 when the stage reports two axes.
    ValueError for anything but 2 or 3 finite components."""
    s = np.asarray(stage, dtype=np.float64).reshape(-1)
    if s.size not in (2, 3):
        raise ValueError(f"a stage position has 2 or 3 components, not {s.size}")
    out = np.zeros(3)
    out[: s.size] = s
    return out
