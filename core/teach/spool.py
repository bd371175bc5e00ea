"""What a session records per LED frame, kept on disk as the session runs, so that a long
run (tens of thousands of frames) holds nothing per frame in memory: the detected groove
(:class:`DetectionLog`; the taught path's document reads it back at the end,
``detections`` in docs/formats.md) and the fused raw points (:class:`RawLog`; viewers
and the path read them back as :class:`RawChunks`).

Records are appended to anonymous temporary files (gone when the log is closed or
collected). A detection: frame index (int64), valid (uint8), point count (int32), then
the points as float64 ``[u, v]`` pairs — exactly what was detected. Raw points: one row
of 14 float64 per point (``p``, ``n``, ``t``, ``frame``, ``width``, ``weight``,
``confidence``, ``step``), the chunks one after the other — exactly what was fused.
"""

from __future__ import annotations

import os
import struct
import tempfile
import threading
from collections.abc import Iterator, Sequence
from typing import overload

import numpy as np
from numpy.typing import NDArray

from core.formats.pathfile import Detection, RawPoints

_HEAD = struct.Struct("<qBi")


class DetectionLog:
    """Append-only log of :class:`~core.formats.pathfile.Detection` (one per LED frame),
    iterated in the order appended; safe to append from one thread while another reads
    (each read sees the records complete at its start)."""

    def __init__(self) -> None:
        self._file = tempfile.TemporaryFile(prefix="seamteach-detections-")
        self._lock = threading.Lock()
        self._count = 0
        self._end = 0

    def append(self, detection: Detection) -> None:
        px = np.ascontiguousarray(detection.seam_px, dtype="<f8").reshape(-1, 2)
        record = _HEAD.pack(int(detection.frame), bool(detection.valid), len(px)) + px.tobytes()
        with self._lock:
            self._file.seek(self._end)
            self._file.write(record)
            self._end += len(record)
            self._count += 1

    def __len__(self) -> int:
        return self._count

    def __iter__(self) -> Iterator[Detection]:
        with self._lock:
            end, offset = self._end, 0
        while offset < end:
            with self._lock:
                self._file.seek(offset)
                frame, valid, n = _HEAD.unpack(self._file.read(_HEAD.size))
                px = np.frombuffer(self._file.read(16 * n), "<f8").reshape(n, 2).astype(float)
            offset += _HEAD.size + 16 * n
            yield Detection(frame, bool(valid), px)

    def close(self) -> None:
        self._file.close()


#: the columns of a raw point's row on disk
_RAW_COLUMNS = 14


def _rows(chunk: RawPoints) -> bytes:
    k = len(chunk)
    rows = np.empty((k, _RAW_COLUMNS), "<f8")
    rows[:, 0:3], rows[:, 3:6] = chunk.p, chunk.n
    rows[:, 6], rows[:, 7], rows[:, 8], rows[:, 9] = (chunk.t, chunk.frame, chunk.width,
                                                      chunk.weight)
    rows[:, 10] = chunk.confidence if len(chunk.confidence) == k else 1.0
    rows[:, 11] = chunk.step if len(chunk.step) == k else np.nan
    return rows.tobytes()


def _points(rows: NDArray[np.float64]) -> RawPoints:
    r = rows.astype(np.float64)  # (a copy: the arrays own their memory)
    return RawPoints(r[:, 0:3], r[:, 3:6], r[:, 6], r[:, 7].astype(np.int64), r[:, 8], r[:, 9],
                     r[:, 10], r[:, 11])


class RawLog:
    """The raw chunks of one session (one :class:`~core.formats.pathfile.RawPoints` per
    fused LED frame, workpiece frame), append-only on disk. A chunk is written once it
    is final; the newest ones, which the session may still replace (a causal point
    refined when its pairing window closes), stay in memory until every chunk before
    them is final. Thread-safe: one thread writes, any thread reads a :meth:`view`."""

    def __init__(self) -> None:
        self._file = tempfile.TemporaryFile(prefix="seamteach-raw-", buffering=0)
        self._fd = self._file.fileno()
        self._lock = threading.Lock()
        # where each chunk on disk starts, in points (one more than chunks on disk)
        self._start = np.zeros(1024, np.int64)
        self._written = 0  # chunks on disk
        self._open: list[RawPoints] = []  # the chunks after them, in memory
        self._final: list[bool] = []  # whether each open chunk is final
        self._open_points = 0

    def append(self, chunk: RawPoints, *, final: bool = True) -> int:
        """Add the next chunk; its index (for :meth:`replace`, while not final)."""
        self._open.append(chunk)
        self._final.append(final)
        self._open_points += len(chunk)
        index = self._written + len(self._open) - 1
        self._flush()
        return index

    def replace(self, index: int, chunk: RawPoints | None = None) -> None:
        """Replace chunk ``index`` (None: keep it) and make it final."""
        k = index - self._written
        if not 0 <= k < len(self._open):
            raise IndexError(f"raw chunk {index} is final or does not exist")
        if chunk is not None:
            self._open_points += len(chunk) - len(self._open[k])
            self._open[k] = chunk
        self._final[k] = True
        self._flush()

    def _flush(self) -> None:
        """Write the final chunks at the head of the open ones."""
        n = 0
        while n < len(self._final) and self._final[n]:
            n += 1
        if not n:
            return
        done = self._open[:n]
        data = b"".join(_rows(c) for c in done)
        end = int(self._start[self._written])
        os.pwrite(self._fd, data, 8 * _RAW_COLUMNS * end)
        with self._lock:
            need = self._written + n + 1
            if need > self._start.size:
                self._start = np.concatenate([self._start, np.zeros(need, np.int64)])
            self._start[self._written + 1:need] = end + np.cumsum([len(c) for c in done])
            self._written += n
            del self._open[:n], self._final[:n]
            self._open_points -= sum(len(c) for c in done)

    def view(self) -> RawChunks:
        """The chunks so far, as they are now (an immutable view)."""
        with self._lock:
            return RawChunks(self, self._written, int(self._start[self._written]),
                             tuple(self._open), self._open_points)

    def _read(self, i0: int, i1: int) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """Rows of the chunks ``i0:i1`` on disk, and where each starts (relative)."""
        with self._lock:
            start = self._start[i0:i1 + 1].copy()
        size = 8 * _RAW_COLUMNS
        data = os.pread(self._fd, int(start[-1] - start[0]) * size, int(start[0]) * size)
        return np.frombuffer(data, "<f8").reshape(-1, _RAW_COLUMNS), start - start[0]

    def close(self) -> None:
        self._file.close()


class RawChunks(Sequence[RawPoints]):
    """The raw chunks of a session at one moment (see :class:`RawLog`): a sequence of
    :class:`~core.formats.pathfile.RawPoints`, the older ones read from disk when asked
    for. Slices are lists."""

    def __init__(self, log: RawLog | None = None, written: int = 0, written_points: int = 0,
                 recent: tuple[RawPoints, ...] = (), recent_points: int = 0) -> None:
        self._log, self._written, self._recent = log, written, recent
        #: raw points in all the chunks
        self.points = written_points + recent_points

    def __len__(self) -> int:
        return self._written + len(self._recent)

    @overload
    def __getitem__(self, index: int) -> RawPoints: ...

    @overload
    def __getitem__(self, index: slice) -> list[RawPoints]: ...

    def __getitem__(self, index: int | slice) -> RawPoints | list[RawPoints]:
        n = len(self)
        if isinstance(index, slice):
            i0, i1, step = index.indices(n)
            if step != 1:
                return [self[i] for i in range(i0, i1, step)]
            return self._range(i0, max(i1, i0))
        i = index + n if index < 0 else index
        if not 0 <= i < n:
            raise IndexError("raw chunk index out of range")
        return self._range(i, i + 1)[0]

    def _range(self, i0: int, i1: int) -> list[RawPoints]:
        out: list[RawPoints] = []
        w = self._written
        if i0 < w and self._log is not None:
            rows, start = self._log._read(i0, min(i1, w))
            out += [_points(rows[start[k]:start[k + 1]]) for k in range(len(start) - 1)]
        out += self._recent[max(i0 - w, 0):max(i1 - w, 0)]
        return out

    def concat(self, index: Sequence[int] | NDArray[np.intp] | None = None) -> RawPoints:
        """The chunks ``index`` (all when None; ascending) as one
        :class:`~core.formats.pathfile.RawPoints`, read in as few reads as runs of
        consecutive chunks."""
        idx = np.arange(len(self)) if index is None else np.asarray(index, np.int64)
        if not idx.size:
            return RawPoints.empty()
        parts: list[RawPoints] = []
        breaks = np.flatnonzero(np.diff(idx) != 1) + 1
        for run in np.split(idx, breaks):
            i0, i1 = int(run[0]), int(run[-1]) + 1
            w = self._written
            if i0 < w and self._log is not None:
                rows, _ = self._log._read(i0, min(i1, w))
                parts.append(_points(rows))
            parts += self._recent[max(i0 - w, 0):max(i1 - w, 0)]
        return RawPoints.concat(parts)


def concat_chunks(chunks: Sequence[RawPoints],
                  index: Sequence[int] | NDArray[np.intp] | None = None) -> RawPoints:
    """The chunks ``index`` (all when None) of any sequence of raw chunks as one."""
    if isinstance(chunks, RawChunks):
        return chunks.concat(index)
    parts = list(chunks) if index is None else [chunks[int(i)] for i in index]
    return RawPoints.concat(parts)
