"""The detected groove of every LED frame, kept on disk as the session runs: a long run
(tens of thousands of frames) does not hold a curve per frame in memory — the taught
path's document reads them back at the end (``detections``, docs/formats.md).

Records are appended to an anonymous temporary file (gone when the log is closed or
collected): frame index (int64), valid (uint8), point count (int32), then the points as
float64 ``[u, v]`` pairs — exactly what was detected.
"""

from __future__ import annotations

import struct
import tempfile
import threading
from collections.abc import Iterator

import numpy as np

from core.formats.pathfile import Detection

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
