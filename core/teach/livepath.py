"""The path while it is being taught, in chunks: only the chunks that new raw points
touch are processed again, so a viewer re-sends only those (a 2 m path is not resent
every frame, and processing costs the same at metre 2 as at metre 0).

The path is a function of the workpiece's y (the stage travels along y, see
:func:`core.teach.path.process`); chunk ``k`` holds the processed points with y in
``[k·L, (k+1)·L)``. A chunk is processed from the raw points of its own y range plus a
margin either side (the local fits and the outlier test see the same neighbourhood as in
the whole-path processing), so chunks meet without a seam in the curve.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from core.formats.pathfile import ProcessedPath, RawPoints
from core.teach.path import PathParams, process
from core.teach.spool import concat_chunks


@dataclass(frozen=True)
class PathChunk:
    """One chunk of a path (workpiece frame, mm): ``p`` M×3 points in travel order,
    ``n`` M×3 unit normals, ``width`` M gap widths (NaN unmeasured); ``key`` its index on
    the y grid; ``lead`` the last point of the chunk before it (3,) or None, so that the
    chunks drawn one after the other form one unbroken line."""

    key: int
    p: NDArray[np.float64]
    n: NDArray[np.float64]
    width: NDArray[np.float64]
    lead: NDArray[np.float64] | None = None

    def __len__(self) -> int:
        return len(self.p)

    @property
    def vertices(self) -> NDArray[np.float64]:
        """The line's vertices, K×3: ``lead`` (when there is one) then ``p``."""
        return self.p if self.lead is None else np.vstack([self.lead[None], self.p])


def _grid(y: NDArray[np.float64], chunk_mm: float) -> NDArray[np.int64]:
    return np.floor(y / chunk_mm).astype(np.int64)


def split_path(path: ProcessedPath, chunk_mm: float = 20.0) -> list[PathChunk]:
    """A processed path cut into chunks on the same y grid as :class:`LivePath`."""
    if not len(path):
        return []
    keys = _grid(path.p[:, 1], chunk_mm)
    out: list[PathChunk] = []
    start = 0
    for i in range(1, len(keys) + 1):
        if i == len(keys) or keys[i] != keys[start]:
            lead = path.p[start - 1].copy() if start > 0 else None
            out.append(PathChunk(int(keys[start]), path.p[start:i], path.n[start:i],
                                 path.width[start:i], lead))
            start = i
    return out


class LivePath:
    """Incremental processing of a growing list of raw chunks (see the module).

    ``update(raw)`` takes the session's raw chunks so far (append-only: the first ones
    must be the ones seen before, or their refinements) and returns the path chunks that
    changed, in y order. Only the newest sequence is kept (a
    :class:`core.teach.spool.RawChunks` reads the older chunks back from disk): what is
    held per raw chunk is its y extent.
    """

    def __init__(self, params: PathParams | None = None, chunk_mm: float = 20.0,
                 margin_mm: float | None = None) -> None:
        if chunk_mm <= 0:
            raise ValueError("chunk_mm must be > 0")
        self.params = params or PathParams()
        self.chunk_mm = float(chunk_mm)
        self.margin_mm = (max(4.0 * self.params.window_mm, 3.0) if margin_mm is None
                          else float(margin_mm))
        self._raw: Sequence[RawPoints] = ()
        self._seen = 0
        self._lo = np.zeros(0)
        self._hi = np.zeros(0)
        self.chunks: dict[int, PathChunk] = {}

    @property
    def seen(self) -> int:
        """Raw chunks consumed so far."""
        return self._seen

    @property
    def points(self) -> int:
        return sum(len(c) for c in self.chunks.values())

    @property
    def length_mm(self) -> float:
        total = 0.0
        for c in self.chunks.values():
            v = c.vertices
            if len(v) > 1:
                total += float(np.linalg.norm(np.diff(v, axis=0), axis=1).sum())
        return total

    def ordered(self) -> list[PathChunk]:
        return [self.chunks[k] for k in sorted(self.chunks)]

    def update(self, raw: Sequence[RawPoints]) -> list[PathChunk]:
        added = list(raw[self._seen:])
        new = [r for r in added if len(r)]
        self._raw, self._seen = raw, self._seen + len(added)
        if not added:
            return []
        self._lo = np.r_[self._lo, [r.p[:, 1].min() if len(r) else math.inf for r in added]]
        self._hi = np.r_[self._hi, [r.p[:, 1].max() if len(r) else -math.inf for r in added]]
        if not new:
            return []
        dirty: set[int] = set()
        for r in new:
            y = r.p[:, 1]
            lo = int(math.floor((y.min() - self.margin_mm) / self.chunk_mm))
            hi = int(math.floor((y.max() + self.margin_mm) / self.chunk_mm))
            dirty.update(range(lo, hi + 1))
        changed: dict[int, PathChunk] = {}
        for key in sorted(dirty):
            chunk = self._process(key)
            if chunk is not None:
                self.chunks[key] = chunk
                changed[key] = chunk
            elif key in self.chunks:  # (cannot lose points, but stay consistent)
                del self.chunks[key]
        # a chunk's lead is its predecessor's last point: re-link those that follow
        for key in sorted(changed):
            after = min((k for k in self.chunks if k > key), default=None)
            if after is not None and after not in changed:
                changed[after] = self._relink(after)
            changed[key] = self._relink(key)
        return [changed[k] for k in sorted(changed)]

    def _relink(self, key: int) -> PathChunk:
        c = self.chunks[key]
        before = max((k for k in self.chunks if k < key), default=None)
        lead = None if before is None else self.chunks[before].p[-1].copy()
        c = PathChunk(c.key, c.p, c.n, c.width, lead)
        self.chunks[key] = c
        return c

    def _process(self, key: int) -> PathChunk | None:
        y0, y1 = key * self.chunk_mm, (key + 1) * self.chunk_mm
        sel = np.flatnonzero((self._hi >= y0 - self.margin_mm) & (self._lo < y1 + self.margin_mm))
        if not sel.size:
            return None
        raw = concat_chunks(self._raw, sel)
        keep = (raw.p[:, 1] >= y0 - self.margin_mm) & (raw.p[:, 1] < y1 + self.margin_mm)
        raw = RawPoints(raw.p[keep], raw.n[keep], raw.t[keep], raw.frame[keep],
                        raw.width[keep], raw.weight[keep], raw.confidence[keep],
                        raw.step[keep])
        path = process(raw, self.params)
        if not len(path):
            return None
        inside = (path.p[:, 1] >= y0) & (path.p[:, 1] < y1)
        if not inside.any():
            return None
        return PathChunk(key, path.p[inside], path.n[inside], path.width[inside])
