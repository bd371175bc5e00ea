"""An accumulated, decimated point cloud in chunks: every voxel keeps the first point
that fell into it, and points are grouped by y chunks (as the path in
:mod:`core.teach.livepath`), so a viewer re-sends only the chunks that grew."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


class VoxelCloud:
    """Points (workpiece frame, mm) decimated to one per ``voxel_mm`` cube, grouped in y
    chunks of ``chunk_mm``; at most ``max_per_chunk`` points a chunk (the rest of a
    full chunk is dropped, so memory stays bounded)."""

    def __init__(self, voxel_mm: float = 0.5, chunk_mm: float = 20.0,
                 max_per_chunk: int = 20_000) -> None:
        if voxel_mm <= 0 or chunk_mm <= 0:
            raise ValueError("voxel_mm and chunk_mm must be > 0")
        self.voxel_mm, self.chunk_mm, self.max_per_chunk = voxel_mm, chunk_mm, max_per_chunk
        self._keys: dict[int, NDArray[np.int64]] = {}
        self._points: dict[int, NDArray[np.float64]] = {}

    def __len__(self) -> int:
        return sum(len(p) for p in self._points.values())

    def chunk(self, key: int) -> NDArray[np.float64]:
        """The points of chunk ``key``, K×3 (mm)."""
        return self._points.get(key, np.zeros((0, 3)))

    def keys(self) -> list[int]:
        return sorted(self._points)

    def add(self, points: NDArray[np.float64]) -> list[int]:
        """Add N×3 points (NaN rows ignored); returns the chunks that grew, in order."""
        p = np.asarray(points, np.float64).reshape(-1, 3)
        p = p[np.isfinite(p).all(axis=1)]
        if not len(p):
            return []
        q = np.floor(p / self.voxel_mm).astype(np.int64)
        # one int64 per voxel: 21 bits per axis (±1 m at 0.5 mm voxels)
        q = np.clip(q + (1 << 20), 0, (1 << 21) - 1)
        vox = (q[:, 0] << 42) | (q[:, 1] << 21) | q[:, 2]
        vox, first = np.unique(vox, return_index=True)
        p = p[first]
        chunks = np.floor(p[:, 1] / self.chunk_mm).astype(np.int64)
        grew = []
        for key in np.unique(chunks):
            sel = chunks == key
            k = int(key)
            old_keys = self._keys.get(k, np.zeros(0, np.int64))
            fresh = ~np.isin(vox[sel], old_keys, assume_unique=True)
            room = self.max_per_chunk - len(old_keys)
            if room <= 0 or not fresh.any():
                continue
            add_keys = vox[sel][fresh][:room]
            add_pts = p[sel][fresh][:room]
            self._keys[k] = np.sort(np.r_[old_keys, add_keys])
            self._points[k] = np.vstack([self.chunk(k), add_pts])
            grew.append(k)
        return grew
