"""What a display may show of a part whose true shape is known (a simulated one): its
surface and its seam as plain data, so that a viewer never needs the simulator."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class TruePart:
    """The true shape of the part under the sensor (workpiece frame, mm).

    ``name``: the part's name; ``key``: changes whenever the shape does (another part,
    seed or placement); ``surface``: S×3 points of the true surface on a grid along the
    seam; ``seam``: M×3 vertices of the true seam polyline (the mean height of the two
    edges), in travel order."""

    name: str
    key: str
    surface: NDArray[np.float32]
    seam: NDArray[np.float64]

    @property
    def bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(lower, upper) corners of the surface's bounding box (3 each, mm)."""
        s = np.asarray(self.surface, dtype=np.float64)
        return s.min(axis=0), s.max(axis=0)
